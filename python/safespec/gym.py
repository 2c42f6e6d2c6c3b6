"""Gymnasium environments from specs, and shields from artifacts.

``SpecEnv(spec_path)`` plays a discrete spec's explicit MDP (the very model ``safespec verify``
checks: true parameters, declared initial states). Observations are the state variables
(int64), actions the spec's labels (``Discrete(len(action_labels))``). ``info["cost"]`` is 1.0 on
a step that enters an unsafe state (the safety-gymnasium convention); an episode terminates in
an unsafe or goal state. The reward is 1.0 on the step that reaches a goal, 0.0 otherwise.

``Shield(env, runtime)`` filters the agent's actions through a compiled discrete shield:
``action_masks()`` is what sb3-contrib's ``MaskablePPO`` reads, and ``step`` replaces a
disallowed action by the shield's nearest safe one (the lowest allowed index), reporting
``shield_interference``, ``original_action`` and ``shielded_action`` in ``info``.
"""

from __future__ import annotations

from typing import Any, Dict, List, Optional, Tuple

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from safespec._native import DiscreteModel, Runtime

__all__ = ["SpecEnv", "Shield"]


class SpecEnv(gym.Env):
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
    mask}`` (with a matching ``Dict`` observation space).
    """

    def __init__(self, env: gym.Env, runtime: Runtime, mode: str = "mask", dict_obs: bool = False) -> None:
        super().__init__(env)
        if mode not in ("mask", "project"):
            raise ValueError(f"mode must be 'mask' or 'project', got {mode!r}")
        if not isinstance(env.action_space, spaces.Discrete):
            raise ValueError("Shield needs a Discrete action space")
        self.runtime = runtime
        self.mode = mode
        self.dict_obs = dict_obs
        shield_labels = runtime.action_labels
        if not shield_labels:
            raise ValueError("the runtime's artifact is not a discrete shield")
        env_labels = getattr(env.unwrapped, "action_labels", shield_labels)
        missing = [l for l in env_labels if l not in shield_labels]
        if missing or len(env_labels) != int(env.action_space.n):
            raise ValueError(f"the shield's actions {shield_labels} do not cover the environment's {env_labels}")
        # env action index -> shield action index
        self._to_shield = np.array([shield_labels.index(l) for l in env_labels], dtype=np.int64)
        self._last_obs: Optional[np.ndarray] = None
        if dict_obs:
            self.observation_space = spaces.Dict(
                {"observations": env.observation_space, "action_mask": spaces.MultiBinary(len(env_labels))}
            )

    def _mask(self, obs: np.ndarray) -> np.ndarray:
        row = self.runtime.action_mask(np.asarray(obs, dtype=np.float64).reshape(1, -1))[0]
        return row[self._to_shield]

    def action_masks(self) -> np.ndarray:
        """Allowed actions in the current state, in the environment's action order."""
        if self._last_obs is None:
            raise RuntimeError("call reset() before action_masks()")
        return self._mask(self._last_obs)

    def _wrap(self, obs: np.ndarray) -> Any:
        self._last_obs = np.asarray(obs)
        if self.dict_obs:
            return {"observations": obs, "action_mask": self._mask(obs).astype(np.int8)}
        return obs

    def reset(self, **kwargs: Any) -> Tuple[Any, Dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        return self._wrap(obs), info

    def step(self, action: Any) -> Tuple[Any, float, bool, bool, Dict[str, Any]]:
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
