"""The physics scene's map from Python: equal to the CLI's bytes, sharded == unsharded, and
`safespec.ray.map` on a local Ray with 2 CPUs."""

from __future__ import annotations

import importlib.util
import subprocess
from pathlib import Path

import pytest

import safespec
from safespec import _native
from conftest import SPECS, cli

SCENE = str(SPECS / "step_descent.safe")


def cli_map(tmp_path: Path, grid: str, *extra: str) -> dict:
    csv, svg = tmp_path / f"m{grid}.csv", tmp_path / f"m{grid}.svg"
    out = {}
    for fmt, key in (("text", "summary"), ("json", "json")):
        run = subprocess.run([cli(), "map", SCENE, "--grid", grid, "--format", fmt, "--out", str(csv), "--svg", str(svg), *extra], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        out[key] = run.stdout
    out["csv"], out["svg"] = csv.read_text(), svg.read_text()
    return out


def test_map_render_equals_the_cli(tmp_path: Path) -> None:
    ours = _native.map_render(SCENE, (5, 3), True)
    assert ours == cli_map(tmp_path, "5x3", "--true")


def test_native_shards_merge_to_the_cli_map(tmp_path: Path) -> None:
    theirs = cli_map(tmp_path, "6x3", "--true")
    docs = [_native.map_shard(SCENE, (6, 3), i, 4, True) for i in (3, 1, 4, 2)]
    assert _native.map_render(SCENE, (6, 3), True, None, docs) == theirs
    # The CLI's own shard files are the same documents.
    path = tmp_path / "s1.json"
    run = subprocess.run([cli(), "map", SCENE, "--grid", "6x3", "--true", "--shard", "1/4", "--out", str(path)], capture_output=True, text=True)
    assert run.returncode == 0, run.stderr
    assert path.read_text() == _native.map_shard(SCENE, (6, 3), 1, 4, True)
    # A missing shard, a wrong grid: coded errors.
    with pytest.raises(safespec.SpecError) as e:
        _native.map_render(SCENE, (6, 3), True, None, docs[:3])
    assert e.value.code == "safespec::E0592"
    with pytest.raises(safespec.SpecError) as e:
        _native.map_render(SCENE, (6, 3), True, None, ["{}"] + docs[1:])
    assert e.value.code == "safespec::E0591"
    with pytest.raises(ValueError):
        _native.map_shard(SCENE, (6, 3), 5, 4, True)
    with pytest.raises(ValueError):
        _native.map_render(SCENE, (0, 3), True)


@pytest.mark.skipif(importlib.util.find_spec("ray") is None, reason="ray is not installed (python/ci.sh installs it)")
def test_ray_map_equals_the_single_process_map(tmp_path: Path) -> None:
    import ray

    import safespec.ray

    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        out = safespec.ray.map(SCENE, grid="6x4", shards=3, use_true=True)
        assert out == cli_map(tmp_path, "6x4", "--true")
        ens = safespec.ray.map(SCENE, grid=(3, 2), shards=2)
        assert ens == _native.map_render(SCENE, (3, 2), False)
    finally:
        ray.shutdown()
