"""MaskablePPO (sb3-contrib) on the cliff-grid spec, masked by the compiled shield.

Not run in CI (it needs torch). For users who have sb3-contrib:

    pip install ./python sb3-contrib gymnasium
    safespec compile specs/cliff_grid.safe -o cliff.json
    python examples/python/maskable_ppo_cliff.py specs/cliff_grid.safe cliff.json [TIMESTEPS]

The shield's ``action_masks()`` is what MaskablePPO reads: the policy only ever samples actions
the verified shield allows, so exploration cannot walk off the cliff except with the slip
probability the shield's bound already accounts for. ``ActionMasker`` works too (shown below);
``Shield`` alone is enough because sb3-contrib looks for an ``action_masks`` method.
The script trains, then runs evaluation episodes and prints how many fell.
"""

from __future__ import annotations

import sys

import numpy as np

import safespec
from safespec.gym import Shield, SpecEnv


def mask_fn(env) -> np.ndarray:
    """The mask function for sb3-contrib's ``ActionMasker``: the shield's allowed actions."""
    return env.action_masks()


def main() -> None:
    try:
        from sb3_contrib import MaskablePPO
        from sb3_contrib.common.wrappers import ActionMasker
    except ImportError:
        sys.exit("this example needs sb3-contrib: pip install sb3-contrib")
    spec, artifact = sys.argv[1], sys.argv[2]
    timesteps = int(sys.argv[3]) if len(sys.argv) > 3 else 20_000
    runtime = safespec.Runtime.load(artifact)
    env = ActionMasker(Shield(SpecEnv(spec, seed=0, max_steps=200), runtime), mask_fn)
    model = MaskablePPO("MlpPolicy", env, seed=0, verbose=0)
    model.learn(total_timesteps=timesteps)
    falls = goals = 0
    episodes = 200
    for ep in range(episodes):
        obs, _ = env.reset(seed=10_000 + ep)
        done = False
        while not done:
            action, _ = model.predict(obs, action_masks=env.action_masks(), deterministic=False)
            obs, reward, term, trunc, info = env.step(int(action))
            falls += int(info["cost"])
            goals += int(info["goal"])
            done = term or trunc
    _, _, worst = runtime.shield
    print(f"{episodes} evaluation episodes: {goals} reached the goal, {falls} fell "
          f"(the shield's verified worst case: P(fall) <= {worst:.4g} per episode)")


if __name__ == "__main__":
    main()
