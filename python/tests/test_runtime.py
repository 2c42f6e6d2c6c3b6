"""Runtime queries against independent references: the CLI's shield rows and the spec's dynamics."""

from __future__ import annotations

import json
import math

import numpy as np

import safespec


def shield_rows(path: str) -> tuple:
    """The shield of an artifact as the CLI wrote it, read without the runtime."""
    art = json.loads(open(path).read())
    shield = art["safety"]
    assert shield["kind"] == "shield"
    return shield["actions"], {tuple(r["state"]): set(r["allowed"]) for r in shield["states"]}


def test_cliff_grid_mask_equals_the_cli_shield(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    labels, rows = shield_rows(artifacts["cliff_grid"])
    assert rt.action_labels == labels
    states = np.array([[x, y] for x in range(-1, 8) for y in range(-1, 5)], dtype=np.float64)
    mask = rt.action_mask(states)
    assert mask.shape == (len(states), len(labels))
    for s, m in zip(states, mask):
        want = rows.get((int(s[0]), int(s[1])), set())
        assert set(np.flatnonzero(m).tolist()) == want, s
        assert sorted(rt.safe_actions(list(s))) == sorted(want)
    # is_safe over every (state, action) pair agrees with the mask.
    n = len(labels)
    ss = np.repeat(states, n, axis=0)
    aa = np.tile(np.arange(n, dtype=np.float64), len(states))
    assert (rt.is_safe(ss, aa) == mask.reshape(-1)).all()
    # Non-integer and NaN states are never safe.
    assert not rt.is_safe(np.array([[0.5, 1.0], [np.nan, 1.0]]), np.array([0.0, 0.0])).any()
    name, bound, worst = rt.shield
    assert worst <= bound


def test_cliff_grid_nearest_safe_is_allowed(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    _, rows = shield_rows(artifacts["cliff_grid"])
    states = np.array([list(s) for s in rows], dtype=np.float64)
    for a in range(len(rt.action_labels)):
        near = rt.nearest_safe(states, np.full(len(states), float(a)))
        for s, v in zip(states, near):
            allowed = rows[(int(s[0]), int(s[1]))]
            if allowed:
                assert int(v) in allowed
                if a in allowed:
                    assert int(v) == a
            else:
                assert math.isnan(v)


def egg_next(x: np.ndarray, u: np.ndarray, p: float) -> np.ndarray:
    """egg_curling's dynamics, written here from the spec: x' = x - max(0, ln(p u))."""
    return x - np.maximum(0.0, np.log(p * u))


def test_egg_curling_is_safe_is_sound_on_random_points(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["egg_curling"])
    rng = np.random.default_rng(7)
    n = 20000
    x = rng.uniform(0.0, 2.0, n)
    # Log-uniform pushes cover the small ones the table allows.
    u = np.exp(rng.uniform(np.log(0.1), np.log(100.0), n))
    safe = rt.is_safe(x.reshape(-1, 1), u.reshape(-1, 1))
    assert safe.dtype == np.bool_ and safe.shape == (n,)
    assert safe.sum() > 100, "the table allows some actions"
    # Sound for every plausible friction: p in [0.5, 10] (the worst case is p = 10).
    for p in np.linspace(0.5, 10.0, 20):
        nxt = egg_next(x[safe], u[safe], p)
        assert (nxt >= 0.0).all(), f"is_safe admitted an action that falls at p={p}"
    # Out of range and NaN are never safe.
    assert not rt.is_safe(np.array([[-0.1], [2.5], [np.nan], [1.0]]), np.array([0.1, 0.1, 0.1, np.nan])).any()


def test_egg_curling_nearest_safe_and_intervals(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["egg_curling"])
    x = np.linspace(0.05, 1.95, 50)
    proposed = np.full(50, 50.0)
    near = rt.nearest_safe(x.reshape(-1, 1), proposed)
    ok = ~np.isnan(near)
    assert ok.any()
    assert rt.is_safe(x[ok].reshape(-1, 1), near[ok].reshape(-1, 1)).all()
    for iv in rt.safe_actions([1.0]):
        lo, hi = iv
        assert lo <= hi
        assert (egg_next(np.array([1.0]), np.array([hi]), 10.0) >= 0).all()
