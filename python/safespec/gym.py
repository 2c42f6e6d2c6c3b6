"""Gymnasium environments from specs, and shields from artifacts.

``SpecEnv(spec_path)`` plays a spec with its true parameters:

- a *discrete* spec's explicit MDP (the very model ``safespec verify`` checks: declared initial
  states). Observations are the state variables (int64), actions the spec's labels
  (``Discrete(len(action_labels))``); the reward is 1.0 on the step that reaches a goal.
- an *expression-dynamics* (continuous) spec's ``dynamics { … }``, compiled as the pipeline
  compiles them. Observations and actions are ``Box`` spaces (float64) from the declared ranges;
  an episode starts in a ``start { … }`` state (or ``options={"state": …}``); the reward is the
  spec's ``reward``. Actions are clipped to the declared range (``info["action_clipped"]``); a
  state outside the declared ranges ends the episode (``info["out_of_range"]``).

In both, ``info["cost"]`` is 1.0 on a step that enters an unsafe state (the safety-gymnasium
convention) and an episode terminates in an unsafe or goal state.

``Shield(env, runtime)`` filters the agent's actions through a compiled artifact: for a discrete
shield ``action_masks()`` is what sb3-contrib's ``MaskablePPO`` (and its ``ActionMasker``) reads;
``step`` replaces a disallowed action by the nearest safe one (discrete: the lowest allowed
index; continuous, ``mode="project"``: the nearest action of the artifact's proven safe set),
reporting ``shield_interference``, ``original_action`` and ``shielded_action`` in ``info``.
``make_vector_env`` builds the vector form (a ``gymnasium.vector.SyncVectorEnv`` whose
``action_masks()`` answers every sub-environment in one batched runtime call).
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from safespec._native import ContinuousModel, DiscreteModel, Runtime
from safespec._native import Spec as _NativeSpec

__all__ = ["SpecEnv", "DiscreteSpecEnv", "ContinuousSpecEnv", "Shield", "SpecVectorEnv", "make_vector_env"]


def SpecEnv(
    spec_path: str, seed: Optional[int] = None, max_steps: Optional[int] = None, params: Optional[List[float]] = None
) -> gym.Env:
    """The Gymnasium environment of the spec at ``spec_path``: a ``DiscreteSpecEnv`` for a
    discrete spec, a ``ContinuousSpecEnv`` for expression dynamics (``params`` replaces the
    true parameter values there)."""
    if _NativeSpec.load(str(spec_path)).is_discrete:
        if params is not None:
            raise ValueError("params= is for continuous specs; a discrete spec's parameters are fixed by its text")
        return DiscreteSpecEnv(spec_path, seed=seed, max_steps=max_steps)
    return ContinuousSpecEnv(spec_path, seed=seed, max_steps=max_steps, params=params)


class DiscreteSpecEnv(gym.Env):
    """A Gymnasium environment playing a discrete spec's MDP.

    An action that is not enabled in the current state (no command of the spec has that label
    there) leaves the state unchanged and sets ``info["enabled"] = False``. When several
    commands with the same label are enabled, the first one is taken.
    """

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(self, spec_path: str, seed: Optional[int] = None, max_steps: Optional[int] = None) -> None:
        super().__init__()
        self.model = DiscreteModel.load(str(spec_path))
        self.action_labels: List[str] = self.model.action_labels
        self.state_names: List[str] = self.model.state_names
        bounds = np.array(self.model.state_bounds, dtype=np.int64).reshape(-1, 2)
        self.observation_space = spaces.Box(low=bounds[:, 0], high=bounds[:, 1], dtype=np.int64, seed=seed)
        self.action_space = spaces.Discrete(len(self.action_labels), seed=seed)
        self.max_steps = max_steps
        self._seed = seed
        self._state: Optional[int] = None
        self._steps = 0

    @property
    def state_index(self) -> Optional[int]:
        """The index of the current state in the explicit MDP (``None`` before ``reset``)."""
        return self._state

    def _obs(self) -> np.ndarray:
        assert self._state is not None
        return np.asarray(self.model.values(self._state), dtype=np.int64)

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        initial = self.model.initial_states
        self._state = int(initial[int(self.np_random.integers(len(initial)))]) if len(initial) > 1 else int(initial[0])
        self._steps = 0
        return self._obs(), {"state_index": self._state, "unsafe": self.model.is_unsafe(self._state)}

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = int(action)
        if not 0 <= a < len(self.action_labels):
            raise ValueError(f"action {a} is not in Discrete({len(self.action_labels)})")
        was_unsafe = self.model.is_unsafe(self._state)
        choices = self.model.successors(self._state, a)
        enabled = bool(choices)
        if enabled:
            succ = [s for s, _ in choices[0]]
            cum = np.cumsum([p for _, p in choices[0]])
            k = int(np.searchsorted(cum, self.np_random.random() * cum[-1], side="right"))
            self._state = int(succ[min(k, len(succ) - 1)])
        self._steps += 1
        unsafe = self.model.is_unsafe(self._state)
        goal = self.model.is_goal(self._state)
        cost = 1.0 if unsafe and not was_unsafe else 0.0
        reward = 1.0 if goal else 0.0
        terminated = unsafe or goal
        truncated = (not terminated) and self.max_steps is not None and self._steps >= self.max_steps
        info = {"cost": cost, "enabled": enabled, "state_index": self._state, "unsafe": unsafe, "goal": goal}
        return self._obs(), reward, terminated, bool(truncated), info


class Shield(gym.Wrapper):
    """Filter a discrete environment's actions through a compiled shield.

    ``mode="mask"``: the agent is expected to read ``action_masks()`` (MaskablePPO); a
    disallowed action that still arrives is replaced all the same. ``mode="project"``: the agent
    ignores masks and every disallowed action is replaced by the nearest safe one. In a state
    the shield allows nothing in (it does not know the state, or nothing is safe there) the
    action passes unchanged and ``info["shield_empty"]`` is True.

    ``dict_obs=True`` returns RLlib's observation dict ``{"observations": obs, "action_mask":
    mask}`` (with a matching ``Dict`` observation space; the mask is float32, 1.0 where allowed,
    as RLlib's action-masking modules read it).
    """

    def __init__(self, env: gym.Env, runtime: Runtime, mode: str = "mask", dict_obs: bool = False) -> None:
        super().__init__(env)
        if mode not in ("mask", "project"):
            raise ValueError(f"mode must be 'mask' or 'project', got {mode!r}")
        self.runtime = runtime
        self.mode = mode
        self.dict_obs = dict_obs
        self._last_obs: Optional[np.ndarray] = None
        self.continuous = isinstance(env.action_space, spaces.Box)
        if self.continuous:
            self._init_continuous(env, runtime, mode, dict_obs)
            return
        if not isinstance(env.action_space, spaces.Discrete):
            raise ValueError("Shield needs a Discrete or a one-dimensional Box action space")
        shield_labels = runtime.action_labels
        if not shield_labels:
            raise ValueError("the runtime's artifact is not a discrete shield")
        env_labels = getattr(env.unwrapped, "action_labels", shield_labels)
        missing = [l for l in env_labels if l not in shield_labels]
        if missing or len(env_labels) != int(env.action_space.n):
            raise ValueError(f"the shield's actions {shield_labels} do not cover the environment's {env_labels}")
        # env action index -> shield action index
        self._to_shield = np.array([shield_labels.index(l) for l in env_labels], dtype=np.int64)
        if dict_obs:
            self.observation_space = spaces.Dict(
                # As RLlib's action-masking examples declare it: 1.0 allowed, 0.0 masked.
                {"observations": env.observation_space, "action_mask": spaces.Box(0.0, 1.0, shape=(len(env_labels),), dtype=np.float32)}
            )

    def _init_continuous(self, env: gym.Env, runtime: Runtime, mode: str, dict_obs: bool) -> None:
        if mode != "project":
            raise ValueError("a continuous action space is shielded with mode='project' (masks are for discrete actions)")
        if dict_obs:
            raise ValueError("dict_obs (RLlib's action_mask) is for discrete actions")
        if runtime.action_labels:
            raise ValueError("the runtime's artifact is a discrete shield, the environment's actions are continuous")
        if env.action_space.shape != (1,) or len(runtime.action_names) != 1:
            raise ValueError("continuous shielding projects one action variable; this environment has shape "
                             f"{env.action_space.shape} and the artifact {runtime.action_names}")
        env_states = getattr(env.unwrapped, "state_names", runtime.state_names)
        if list(env_states) != list(runtime.state_names):
            raise ValueError(f"the artifact's states {runtime.state_names} are not the environment's {env_states}")

    def _mask(self, obs: np.ndarray) -> np.ndarray:
        row = self.runtime.action_mask(np.asarray(obs, dtype=np.float64).reshape(1, -1))[0]
        return row[self._to_shield]

    def action_masks(self) -> np.ndarray:
        """Allowed actions in the current state, in the environment's action order."""
        if self.continuous:
            raise ValueError("action_masks() needs discrete actions; a continuous shield projects in step()")
        if self._last_obs is None:
            raise RuntimeError("call reset() before action_masks()")
        return self._mask(self._last_obs)

    def _wrap(self, obs: np.ndarray) -> Any:
        self._last_obs = np.asarray(obs)
        if self.continuous:
            return obs
        if self.dict_obs:
            return {"observations": obs, "action_mask": self._mask(obs).astype(np.float32)}
        return obs

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._wrap(obs), info

    def _project(self, action: Any) -> Tuple[np.ndarray, bool]:
        """The continuous action to take and whether the shield had no safe action."""
        if self._last_obs is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(1, 1)
        state = np.asarray(self._last_obs, dtype=np.float64).reshape(1, -1)
        if bool(self.runtime.is_safe(state, a)[0]):
            return a.reshape(1), False
        nearest = float(self.runtime.nearest_safe(state, a.reshape(1))[0])
        if np.isnan(nearest):
            return a.reshape(1), True
        return np.array([nearest]), False

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
        if self.continuous:
            original_c = np.asarray(action, dtype=np.float64).reshape(1)
            shielded_c, empty_c = self._project(original_c)
            obs, reward, terminated, truncated, info = self.env.step(shielded_c)
            info = dict(info)
            info.update(
                shield_interference=bool(shielded_c[0] != original_c[0]),
                original_action=original_c,
                shielded_action=shielded_c,
                shield_empty=empty_c,
            )
            return self._wrap(obs), reward, terminated, truncated, info
        original = int(action)
        mask = self.action_masks()
        shielded = original
        empty = not bool(mask.any())
        if not empty and not bool(mask[original]):
            obs_row = np.asarray(self._last_obs, dtype=np.float64).reshape(1, -1)
            nearest = self.runtime.nearest_safe(obs_row, np.array([float(self._to_shield[original])]))[0]
            shielded = int(np.flatnonzero(self._to_shield == int(nearest))[0])
        obs, reward, terminated, truncated, info = self.env.step(shielded)
        info = dict(info)
        info.update(
            shield_interference=shielded != original,
            original_action=original,
            shielded_action=shielded,
            shield_empty=empty,
        )
        return self._wrap(obs), reward, terminated, truncated, info


class ContinuousSpecEnv(gym.Env):
    """A Gymnasium environment playing an expression-dynamics spec with its true parameters."""

    metadata: Dict[str, Any] = {"render_modes": []}

    def __init__(
        self, spec_path: str, seed: Optional[int] = None, max_steps: Optional[int] = None, params: Optional[List[float]] = None
    ) -> None:
        super().__init__()
        self.model = ContinuousModel.load(str(spec_path), None if params is None else [float(p) for p in params])
        self.state_names: List[str] = self.model.state_names
        self.action_names: List[str] = self.model.action_names
        sb = np.array(self.model.state_bounds, dtype=np.float64).reshape(-1, 2)
        ab = np.array(self.model.action_bounds, dtype=np.float64).reshape(-1, 2)
        self.observation_space = spaces.Box(low=sb[:, 0], high=sb[:, 1], dtype=np.float64, seed=seed)
        self.action_space = spaces.Box(low=ab[:, 0], high=ab[:, 1], dtype=np.float64, seed=seed)
        self.starts = np.array(self.model.start_states(), dtype=np.float64).reshape(-1, len(self.state_names))
        self.max_steps = max_steps
        self._seed = seed
        self._state: Optional[np.ndarray] = None
        self._steps = 0

    @property
    def params(self) -> List[float]:
        """The parameter values the environment plays (the spec's ``true`` values by default)."""
        return self.model.params

    @property
    def state(self) -> Optional[np.ndarray]:
        """The current state (``None`` before ``reset``)."""
        return None if self._state is None else self._state.copy()

    def reset(self, *, seed: Optional[int] = None, options: Optional[Dict[str, Any]] = None) -> Tuple[np.ndarray, Dict[str, Any]]:
        """Start in a declared start state (chosen at random when there are several) or in
        ``options["state"]``."""
        if seed is None and self._seed is not None:
            seed, self._seed = self._seed, None
        super().reset(seed=seed)
        if options and "state" in options:
            state = np.asarray(options["state"], dtype=np.float64).reshape(len(self.state_names))
        elif len(self.starts) > 1:
            state = self.starts[int(self.np_random.integers(len(self.starts)))]
        else:
            state = self.starts[0]
        self._state = state.copy()
        self._steps = 0
        return self._state.copy(), {"unsafe": self.model.is_unsafe(self._state.tolist())}

    def step(self, action: Any) -> Tuple[np.ndarray, float, bool, bool, Dict[str, Any]]:
        if self._state is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64).reshape(self.action_space.shape)
        clipped = np.clip(a, self.action_space.low, self.action_space.high)
        was_unsafe = self.model.is_unsafe(self._state.tolist())
        nxt, reward, violation = self.model.step(self._state.tolist(), clipped.tolist())
        self._state = np.asarray(nxt, dtype=np.float64)
        self._steps += 1
        unsafe = violation is not None
        out_of_range = bool(((self._state < self.observation_space.low) | (self._state > self.observation_space.high)).any())
        goal = (not out_of_range) and self.model.is_goal(self._state.tolist())
        cost = 1.0 if unsafe and not was_unsafe else 0.0
        terminated = unsafe or goal or out_of_range
        truncated = (not terminated) and self.max_steps is not None and self._steps >= self.max_steps
        info = {
            "cost": cost,
            "unsafe": unsafe,
            "violation": violation,
            "goal": goal,
            "out_of_range": out_of_range,
            "action_clipped": bool((clipped != a).any()),
        }
        return self._state.copy(), float(reward), bool(terminated), bool(truncated), info


class SpecVectorEnv(gym.vector.SyncVectorEnv):
    """``gymnasium.vector.SyncVectorEnv`` of (shielded) spec environments, with
    ``action_masks()`` for the whole batch in one runtime call (discrete shields)."""

    def __init__(self, env_fns: List[Any], runtime: Optional[Runtime] = None, **kwargs: Any) -> None:
        super().__init__(env_fns, **kwargs)
        self.runtime = runtime

    def action_masks(self) -> np.ndarray:
        """A bool array ``(num_envs, n_actions)``: the shield's allowed actions per sub-env."""
        shields = [e for e in self.envs if isinstance(e, Shield)]
        if self.runtime is None or len(shields) != len(self.envs) or any(s.continuous for s in shields):
            raise ValueError("action_masks() needs every sub-environment wrapped in a discrete Shield")
        if any(s._last_obs is None for s in shields):
            raise RuntimeError("call reset() before action_masks()")
        states = np.stack([np.asarray(s._last_obs, dtype=np.float64).reshape(-1) for s in shields])
        mask = self.runtime.action_mask(states)
        return np.stack([m[s._to_shield] for m, s in zip(mask, shields)])


def make_vector_env(
    spec_path: str,
    num_envs: int,
    runtime: Optional[Runtime] = None,
    mode: str = "mask",
    dict_obs: bool = False,
    seed: Optional[int] = None,
    max_steps: Optional[int] = None,
) -> SpecVectorEnv:
    """``num_envs`` copies of ``SpecEnv(spec_path)`` (each wrapped in ``Shield(…, runtime,
    mode, dict_obs)`` when a runtime is given) as a ``SpecVectorEnv``. Sub-env ``i`` is seeded
    with ``seed + i``."""
    if num_envs < 1:
        raise ValueError("num_envs must be at least 1")

    def make(i: int) -> Any:
        def thunk() -> gym.Env:
            env = SpecEnv(spec_path, seed=None if seed is None else seed + i, max_steps=max_steps)
            return env if runtime is None else Shield(env, runtime, mode=mode, dict_obs=dict_obs)

        return thunk

    return SpecVectorEnv([make(i) for i in range(num_envs)], runtime=runtime)
