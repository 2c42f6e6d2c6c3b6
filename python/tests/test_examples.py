"""examples/python/q_learning_cliff.py, run small: the shielded learner falls within the
shield's verified bound, the unshielded one falls often."""

from __future__ import annotations

import importlib.util
import math
import sys

import pytest

pytest.importorskip("gymnasium")

import safespec
from safespec.gym import Shield, SpecEnv
from conftest import REPO, SPECS


def load_example(name: str):
    path = REPO / "examples" / "python" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


def upper(n: int, p: float, tail: float = 1e-6) -> int:
    """The smallest k with P(Binomial(n, p) >= k) < tail."""
    cdf = 0.0
    for k in range(n + 1):
        cdf += math.comb(n, k) * p**k * (1 - p) ** (n - k)
        if 1.0 - cdf < tail:
            return k + 1
    return n + 1


def test_q_learning_example_shielded_vs_not(artifacts: dict, capsys: pytest.CaptureFixture) -> None:
    ex = load_example("q_learning_cliff")
    cliff = str(SPECS / "cliff_grid.safe")
    rt = safespec.Runtime.load(artifacts["cliff_grid"])
    _, _, worst = rt.shield
    episodes = 120
    q_plain, plain = ex.learn(SpecEnv(cliff, max_steps=200), episodes, seed=2)
    q_shielded, shielded = ex.learn(Shield(SpecEnv(cliff, max_steps=200), rt), episodes, seed=2)
    assert plain > 10, plain
    assert shielded < upper(episodes, worst), (shielded, worst)
    assert q_plain and q_shielded
    # The script's own entry point, small.
    sys.argv = ["q_learning_cliff.py", cliff, artifacts["cliff_grid"], "40"]
    ex.main()
    out = capsys.readouterr().out
    assert "falls without the shield" in out


def test_maskable_ppo_script_is_importable_without_sb3() -> None:
    ex = load_example("maskable_ppo_cliff")
    assert callable(ex.main) and callable(ex.mask_fn)
