"""SpecEnv costs and the Shield wrapper on cliff_grid."""

from __future__ import annotations

import math

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import safespec
from safespec.gym import Shield, SpecEnv
from conftest import SPECS

CLIFF = str(SPECS / "cliff_grid.safe")


def in_cliff(obs: np.ndarray) -> bool:
    """cliff_grid's unsafe predicate, written here from the spec: y == 0 & 0 < x < W - 1."""
    x, y = int(obs[0]), int(obs[1])
    return y == 0 and 0 < x < 5


def run(env: gym.Env, episodes: int, seed: int, masked: bool = False) -> tuple:
    rng = np.random.default_rng(seed)
    falls = 0
    interferences = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            if masked:
                allowed = np.flatnonzero(env.action_masks())
                a = int(rng.choice(allowed)) if len(allowed) else int(rng.integers(env.action_space.n))
            else:
                a = int(rng.integers(env.action_space.n))
            obs, _, term, trunc, info = env.step(a)
            assert info["cost"] == (1.0 if in_cliff(obs) else 0.0)
            interferences += int(info.get("shield_interference", False))
            falls += int(info["cost"])
            done = term or trunc
    return falls, interferences


def test_env_spaces_and_costs() -> None:
    env = SpecEnv(CLIFF, seed=3, max_steps=200)
    assert env.action_space.n == 4
    assert env.observation_space.shape == (2,)
    obs, info = env.reset()
    assert obs.tolist() == [0, 0]
    assert env.observation_space.contains(obs)
    # Moving right from the start corner enters the cliff, or slips and stays put (p = 0.1).
    right = env.action_labels.index("right")
    for _ in range(50):
        obs, reward, term, trunc, info = env.step(right)
        if term:
            break
        assert obs.tolist() == [0, 0] and info["cost"] == 0.0
    assert obs.tolist() == [1, 0]
    assert info["cost"] == 1.0 and term and reward == 0.0 and info["unsafe"]


def test_env_is_deterministic_under_a_seed() -> None:
    a = run(SpecEnv(CLIFF, max_steps=100), 20, seed=11)
    b = run(SpecEnv(CLIFF, max_steps=100), 20, seed=11)
    assert a == b


def binomial_upper(n: int, p: float, tail: float = 1e-6) -> int:
    """The smallest k with P(Binomial(n, p) >= k) < tail."""
    cdf = 0.0
    for k in range(n + 1):
        cdf += math.comb(n, k) * p**k * (1 - p) ** (n - k)
        if 1.0 - cdf < tail:
            return k + 1
    return n + 1


def test_shielded_random_agent_falls_within_the_bound(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    _, bound, worst = rt.shield
    episodes = 300
    unshielded, _ = run(SpecEnv(CLIFF, max_steps=300), episodes, seed=1)
    projected, interferences = run(Shield(SpecEnv(CLIFF, max_steps=300), rt, mode="project"), episodes, seed=1)
    masked, masked_interf = run(Shield(SpecEnv(CLIFF, max_steps=300), rt, mode="mask"), episodes, seed=1, masked=True)
    limit = binomial_upper(episodes, worst)
    assert unshielded > episodes // 4, unshielded
    assert projected < limit, (projected, limit)
    assert masked < limit, (masked, limit)
    assert interferences > 0
    assert masked_interf == 0


def test_shield_info_and_rllib_dict(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    env = Shield(SpecEnv(CLIFF, seed=0, max_steps=50), rt, dict_obs=True)
    obs, _ = env.reset()
    assert set(obs) == {"observations", "action_mask"}
    assert env.observation_space.contains(obs)
    right = env.unwrapped.action_labels.index("right")
    mask = env.action_masks()
    assert not mask[right], "the shield forbids stepping into the cliff from the start"
    obs, _, _, _, info = env.step(right)
    assert info["shield_interference"] and info["original_action"] == right
    assert mask[info["shielded_action"]]
    assert info["cost"] == 0.0
