"""The vector form: SpecVectorEnv's batched masks against each sub-env's, RLlib's dict
observations through it, and continuous sub-environments."""

from __future__ import annotations

import numpy as np
import pytest

gym = pytest.importorskip("gymnasium")

import safespec
from safespec.gym import Shield, SpecEnv, SpecVectorEnv, make_vector_env
from conftest import SPECS

CLIFF = str(SPECS / "cliff_grid.safe")


def test_vector_masks_equal_each_sub_env(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    venv = make_vector_env(CLIFF, 4, runtime=rt, seed=3, max_steps=40)
    assert isinstance(venv, SpecVectorEnv) and isinstance(venv, gym.vector.SyncVectorEnv)
    obs, _ = venv.reset(seed=3)
    assert obs.shape == (4, 2)
    rng = np.random.default_rng(0)
    falls = 0
    for _ in range(60):
        masks = venv.action_masks()
        assert masks.shape == (4, 4)
        for m, e in zip(masks, venv.envs):
            assert (m == e.action_masks()).all()
        # One allowed action per sub-env.
        actions = np.array([int(rng.choice(np.flatnonzero(m))) if m.any() else 0 for m in masks])
        obs, _, term, trunc, info = venv.step(actions)
        # Sub-envs that were reset in this step (all at once after max_steps) report no cost.
        falls += int(np.sum(info.get("cost", 0.0)))
        assert not np.any(info.get("shield_interference", False))
    assert falls == 0 or falls <= 2  # the shield's bound is small; a fall is possible, not likely


def test_vector_dict_observations_for_rllib(artifacts: dict) -> None:
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    venv = make_vector_env(CLIFF, 3, runtime=rt, dict_obs=True, seed=1, max_steps=20)
    obs, _ = venv.reset(seed=1)
    assert set(obs) == {"observations", "action_mask"}
    assert obs["observations"].shape == (3, 2) and obs["action_mask"].shape == (3, 4)
    assert (obs["action_mask"].astype(bool) == venv.action_masks()).all()
    assert venv.single_observation_space.contains({"observations": obs["observations"][0], "action_mask": obs["action_mask"][0]})


def test_vector_without_runtime_and_continuous() -> None:
    venv = make_vector_env(str(SPECS / "braking_cart.safe"), 2, seed=0, max_steps=5)
    obs, _ = venv.reset(seed=0)
    assert obs.shape == (2, 2)
    obs, _, _, _, info = venv.step(np.zeros((2, 1)))
    assert np.allclose(obs[:, 0], 0.2)
    with pytest.raises(ValueError):
        venv.action_masks()
    with pytest.raises(ValueError):
        make_vector_env(CLIFF, 0)
