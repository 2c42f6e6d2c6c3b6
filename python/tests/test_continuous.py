"""Expression-dynamics specs: ContinuousModel against hand-written dynamics, the continuous
SpecEnv (spaces, true parameters, costs, termination), is_safe soundness against the spec's own
dynamics on random points, and Shield(mode="project")."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import safespec
from safespec.gym import ContinuousSpecEnv, Shield, SpecEnv
from conftest import SPECS

BRAKE = str(SPECS / "braking_cart.safe")
RAIL = str(SPECS / "double_integrator.safe")
EGG = str(SPECS / "egg_curling.safe")


def brake_next(x: np.ndarray, v: np.ndarray, b: np.ndarray, mu: float) -> tuple:
    """braking_cart's dynamics, written here from the spec."""
    return x + 0.1 * v, np.maximum(0.0, v - 0.1 * 2 * mu * b)


def test_model_steps_like_the_spec() -> None:
    m = safespec.ContinuousModel.load(BRAKE)
    assert m.state_names == ["x", "v"] and m.action_names == ["b"] and m.param_names == ["mu"]
    assert m.params == [0.5]
    assert m.state_bounds == [(0.0, 10.0), (0.0, 5.0)]
    assert m.action_bounds == [(0.0, 3.0)]
    assert m.start_states() == [[0.0, 2.0]]
    rng = np.random.default_rng(3)
    s = np.column_stack([rng.uniform(0, 10, 500), rng.uniform(0, 5, 500)])
    a = rng.uniform(0, 3, (500, 1))
    nxt, reward, unsafe = m.step_batch(s, a)
    x2, v2 = brake_next(s[:, 0], s[:, 1], a[:, 0], 0.5)
    assert np.allclose(nxt[:, 0], x2) and np.allclose(nxt[:, 1], v2)
    assert (unsafe == (x2 > 9.5)).all()
    assert np.allclose(reward, x2 - 0.1 * a[:, 0])
    # One step agrees with the batch; other parameters per row.
    one = m.step(s[0].tolist(), a[0].tolist())
    assert np.allclose(one[0], nxt[0]) and one[2] == ("crashed" if unsafe[0] else None)
    mus = rng.uniform(0.2, 0.8, (500, 1))
    nxt2, _, _ = m.step_batch(s, a, mus)
    assert np.allclose(nxt2[:, 1], brake_next(s[:, 0], s[:, 1], a[:, 0], mus[:, 0])[1])
    assert m.is_unsafe([9.6, 0.0]) and not m.is_unsafe([9.4, 0.0])
    with pytest.raises(ValueError):
        m.step_batch(s, a[:10])
    with pytest.raises(ValueError):
        safespec.ContinuousModel.load(str(SPECS / "cliff_grid.safe"))


def test_continuous_env_spaces_costs_and_termination() -> None:
    env = SpecEnv(BRAKE, seed=0, max_steps=500)
    assert isinstance(env, ContinuousSpecEnv)
    assert isinstance(env.observation_space, gym.spaces.Box) and env.observation_space.shape == (2,)
    assert env.observation_space.low.tolist() == [0.0, 0.0] and env.observation_space.high.tolist() == [10.0, 5.0]
    assert env.action_space.low.tolist() == [0.0] and env.action_space.high.tolist() == [3.0]
    assert env.params == [0.5]
    obs, info = env.reset()
    assert obs.tolist() == [0.0, 2.0] and not info["unsafe"]
    # No brake: the cart rolls into the wall; cost 1 exactly on the step that crosses x = 9.5.
    costs, steps = [], 0
    done = False
    while not done:
        obs, reward, term, trunc, info = env.step(np.array([0.0]))
        costs.append(info["cost"])
        steps += 1
        done = term or trunc
    assert term and info["unsafe"] and info["violation"] == "crashed"
    assert costs[-1] == 1.0 and sum(costs) == 1.0
    assert obs[0] > 9.5 and steps == 48  # x = 0.2 * k > 9.5 first at k = 48
    # Full brake from the start: stops, never unsafe, truncated at max_steps.
    env = SpecEnv(BRAKE, seed=0, max_steps=30)
    env.reset()
    for _ in range(30):
        obs, _, term, trunc, info = env.step(np.array([5.0]))  # clipped to 3
        assert info["cost"] == 0.0 and info["action_clipped"]
    assert trunc and not term and obs[1] == 0.0
    # Another start state, other true parameters.
    env = SpecEnv(BRAKE, params=[0.8])
    obs, _ = env.reset(options={"state": [9.0, 1.0]})
    assert obs.tolist() == [9.0, 1.0]
    obs, *_ = env.step(np.array([1.0]))
    assert np.allclose(obs, brake_next(np.array(9.0), np.array(1.0), np.array(1.0), 0.8))


def test_out_of_range_ends_the_episode() -> None:
    env = SpecEnv(RAIL, max_steps=100)
    env.reset(options={"state": [0.0, 0.99]})
    obs, _, term, _, info = env.step(np.array([1.0]))
    assert obs[1] > 1.0 and info["out_of_range"] and term and info["cost"] == 0.0


@pytest.fixture(scope="module")
def rail_artifact(tmp_path_factory: pytest.TempPathFactory) -> str:
    out = tmp_path_factory.mktemp("rail") / "rail.json"
    report = safespec.Spec.load(RAIL).compile(out=str(out))
    assert report["summary"].startswith("sound invariant action table"), report
    return str(out)


def test_is_safe_is_sound_against_the_specs_own_dynamics(rail_artifact: str) -> None:
    """Every (state, action) the invariant table admits keeps the next state off both walls for
    every parameter of the plausible box (a grid of g), and the next state again has a safe
    action: the set is invariant, checked by stepping the spec's dynamics."""
    rt = safespec.Runtime.load(rail_artifact)
    m = safespec.ContinuousModel.load(RAIL)
    rng = np.random.default_rng(11)
    n = 20000
    s = rng.uniform(-1, 1, (n, 2))
    a = rng.uniform(-1, 1, (n, 1))
    safe = rt.is_safe(s, a)
    assert safe.dtype == np.bool_ and safe.sum() > 500, safe.sum()
    s, a = s[safe], a[safe]
    for g in np.linspace(0.5, 1.0, 11):
        nxt, _, unsafe = m.step_batch(s, a, np.array([g]))
        assert not unsafe.any(), f"is_safe admitted a step into a wall at g={g}"
        # Invariance: from every successor some action is safe again.
        probe = rt.nearest_safe(nxt, np.zeros(len(nxt)))
        assert not np.isnan(probe).any(), f"a successor at g={g} left the invariant set"
    # The check has teeth: below the plausible gain (weaker brakes than the table was proven
    # for) some admitted steps leave the invariant set.
    nxt, _, _ = m.step_batch(s, a, np.array([0.1]))
    assert np.isnan(rt.nearest_safe(nxt, np.zeros(len(nxt)))).any()
    # Unsafe-for-sure points are never admitted: hard towards a wall, at it.
    assert not rt.is_safe(np.array([[0.89, 1.0]]), np.array([[1.0]])).any()


def test_vector_env_of_projected_continuous_envs(rail_artifact: str) -> None:
    from safespec.gym import make_vector_env

    rt = safespec.Runtime.load(rail_artifact)
    venv = make_vector_env(RAIL, 3, runtime=rt, mode="project", seed=2, max_steps=50)
    obs, _ = venv.reset(seed=2)
    assert obs.shape == (3, 2)
    falls = interferences = 0
    for _ in range(50):
        obs, _, _, _, info = venv.step(np.ones((3, 1)))  # always full push towards the right wall
        falls += int(np.sum(info.get("cost", 0.0)))
        interferences += int(np.sum(info.get("shield_interference", False)))
    assert falls == 0 and interferences > 0
    with pytest.raises(ValueError):
        venv.action_masks()


def test_project_shield_keeps_a_random_agent_on_the_rail(rail_artifact: str) -> None:
    rt = safespec.Runtime.load(rail_artifact)
    episodes, horizon = 30, 60
    falls_plain = falls_shielded = interferences = 0
    for shielded in (False, True):
        env = SpecEnv(RAIL, seed=5, max_steps=horizon)
        if shielded:
            env = Shield(env, rt, mode="project")
        rng = np.random.default_rng(5)
        for ep in range(episodes):
            env.reset(seed=ep)
            done = False
            while not done:
                a = rng.choice([-1.0, 1.0], size=1) if rng.random() < 0.9 else rng.uniform(-1, 1, 1)
                _, _, term, trunc, info = env.step(a)
                if shielded:
                    falls_shielded += int(info["cost"])
                    interferences += int(info["shield_interference"])
                    assert not info["shield_empty"]
                    if info["shield_interference"]:
                        assert info["shielded_action"][0] != info["original_action"][0]
                else:
                    falls_plain += int(info["cost"])
                done = term or trunc
    assert falls_plain > 3, falls_plain
    assert falls_shielded == 0, "the invariant table is sound for the true gain"
    assert interferences > 0


def test_project_shield_refuses_masks_and_mismatches(rail_artifact: str, artifacts: dict) -> None:
    rt = safespec.Runtime.load(rail_artifact)
    with pytest.raises(ValueError):
        Shield(SpecEnv(RAIL), rt, mode="mask")
    with pytest.raises(ValueError):
        Shield(SpecEnv(RAIL), safespec.Runtime.load(artifacts["cliff_grid"]), mode="project")
    with pytest.raises(ValueError):
        Shield(SpecEnv(BRAKE), safespec.Runtime.load(artifacts["egg_curling"]), mode="project")
    env = Shield(SpecEnv(RAIL), rt, mode="project")
    env.reset()
    with pytest.raises(ValueError):
        env.action_masks()


# The checker's advice (normalise Box actions; egg_curling's fallen state x < 0 lies outside
# the declared range, and ends the episode) is not an error.
@pytest.mark.filterwarnings("ignore::UserWarning")
@pytest.mark.parametrize("name", ["cliff_grid", "braking_cart", "double_integrator", "egg_curling"])
def test_envs_pass_gymnasiums_env_checker(name: str) -> None:
    from gymnasium.utils.env_checker import check_env

    check_env(SpecEnv(str(SPECS / f"{name}.safe"), max_steps=50), skip_render_check=True)
