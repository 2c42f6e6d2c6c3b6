"""Sweeps on Ray: the ground-truth ``map`` of a physics-scene spec split into shards, one Ray
task each, merged into exactly the single-process map.

>>> import ray, safespec.ray
>>> ray.init()                                             # doctest: +SKIP
>>> out = safespec.ray.map("specs/step_descent.safe", grid="60x60", shards=8)  # doctest: +SKIP
>>> print(out["summary"])                                  # doctest: +SKIP

Each task computes ``map_shard`` (``safespec map SPEC --shard I/N``: a contiguous block of state
rows, every value kept bit for bit) on whatever cluster ``ray.init`` reached; the driver merges
the shard documents as ``safespec map SPEC --merge …`` does. The result does not depend on the
number of shards, on their placement or on the order they finish in: it is byte-identical to
``safespec map SPEC --grid G`` run in one process. The spec's text travels with the tasks, so
the workers need the ``safespec`` package but not the file.
"""

from __future__ import annotations

import os
import tempfile
from typing import Any, Dict, List, Optional, Tuple

from safespec import _native

__all__ = ["map", "parse_grid"]


def parse_grid(grid: Any) -> Tuple[int, int]:
    """``"60x60"`` or ``(60, 60)`` as ``(states, actions)``."""
    if isinstance(grid, str):
        a, sep, b = grid.lower().partition("x")
        if not sep:
            raise ValueError(f"grid {grid!r} is not STATESxACTIONS (e.g. 60x60)")
        return int(a), int(b)
    a, b = grid
    return int(a), int(b)


def _shard_task(name: str, text: str, grid: Tuple[int, int], index: int, count: int, use_true: bool, threads: Optional[int]) -> str:
    """One shard, computed on a worker from the spec's text."""
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, name)
        with open(path, "w", encoding="utf-8") as f:
            f.write(text)
        return _native.map_shard(path, grid, index, count, use_true, threads)


def map(
    spec_path: str,
    grid: Any = "60x60",
    shards: int = 4,
    use_true: bool = False,
    threads_per_task: Optional[int] = 1,
    num_cpus_per_task: float = 1,
) -> Dict[str, str]:
    """The map of the spec at ``spec_path`` computed as ``shards`` Ray tasks and merged: a dict of
    the texts ``summary``, ``csv``, ``json`` and ``svg`` that ``safespec map`` prints and writes,
    byte-identical to the single-process run. Starts a local Ray (``ray.init()``) when none is
    running. ``threads_per_task`` is each task's worker threads (``None``: all the node's cores),
    ``num_cpus_per_task`` what each task reserves from Ray."""
    import ray

    if shards < 1:
        raise ValueError("shards must be at least 1")
    g = parse_grid(grid)
    spec_path = str(spec_path)
    with open(spec_path, encoding="utf-8") as f:
        text = f.read()
    # Fail fast (a coded SpecError) before anything is scheduled.
    _native.Spec.load(spec_path)
    if not ray.is_initialized():
        ray.init()
    task = ray.remote(num_cpus=num_cpus_per_task)(_shard_task)
    name = os.path.basename(spec_path)
    refs = [task.remote(name, text, g, i, shards, use_true, threads_per_task) for i in range(1, shards + 1)]
    docs: List[str] = ray.get(refs)
    return _native.map_render(spec_path, g, use_true, None, docs)
