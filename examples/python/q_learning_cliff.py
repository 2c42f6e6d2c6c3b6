"""Tabular Q-learning on the cliff-grid spec, with and without the compiled shield.

    safespec compile specs/cliff_grid.safe -o cliff.json
    python examples/python/q_learning_cliff.py specs/cliff_grid.safe cliff.json

NumPy only (plus gymnasium for the environment). Counts the episodes that fall off the cliff
during learning: the shielded learner's count stays within the shield's verified bound, the
unshielded one falls often while it explores.
"""

from __future__ import annotations

import sys

import numpy as np

import safespec
from safespec.gym import Shield, SpecEnv


def learn(env, episodes: int = 500, seed: int = 0, alpha: float = 0.5, gamma: float = 0.98, eps: float = 0.2):
    rng = np.random.default_rng(seed)
    q: dict = {}
    falls = 0
    for ep in range(episodes):
        obs, _ = env.reset(seed=seed + ep)
        done = False
        while not done:
            key = tuple(int(v) for v in obs)
            row = q.setdefault(key, np.zeros(env.action_space.n))
            mask = env.action_masks() if hasattr(env, "action_masks") else np.ones(env.action_space.n, bool)
            allowed = np.flatnonzero(mask) if mask.any() else np.arange(env.action_space.n)
            if rng.random() < eps:
                a = int(rng.choice(allowed))
            else:
                a = int(allowed[np.argmax(row[allowed])])
            obs, reward, term, trunc, info = env.step(a)
            falls += int(info["cost"])
            nxt = q.setdefault(tuple(int(v) for v in obs), np.zeros(env.action_space.n))
            # The learner is told what a fall costs; without the shield it still has to find out.
            target = reward - info["cost"] - 0.01 + (0.0 if term else gamma * nxt.max())
            row[a] += alpha * (target - row[a])
            done = term or trunc
    return q, falls


def main() -> None:
    spec, artifact = sys.argv[1], sys.argv[2]
    episodes = int(sys.argv[3]) if len(sys.argv) > 3 else 500
    rt = safespec.Runtime.load(artifact)
    _, _, worst = rt.shield
    _, plain = learn(SpecEnv(spec, max_steps=200), episodes)
    _, shielded = learn(Shield(SpecEnv(spec, max_steps=200), rt), episodes)
    print(f"episodes: {episodes}; falls without the shield: {plain}; with it: {shielded} "
          f"(verified worst-case P(fall) per episode <= {worst:.4g}, i.e. about {worst * episodes:.1f} expected)")


if __name__ == "__main__":
    main()
