"""Speed-up of `safespec.ray.map` over the single-process map on this machine.

    python python/bench/ray_map.py [SPEC] [GRID] [--true]

Times (best of 2): the one-process map with 1 worker thread and with all cores
(`_native.map_render`), then `safespec.ray.map` with 2 and 4 shards (1 thread per task) on a
local Ray with every CPU. Checks that every result is byte-identical, and prints episodes per
second (one episode = one (state, action, instance) physics simulation).
"""

from __future__ import annotations

import os
import sys
import time

import ray

import safespec.ray
from safespec import _native


def best(f, n: int = 2) -> tuple:
    times, out = [], None
    for _ in range(n):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return min(times), out


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    use_true = "--true" in sys.argv
    spec = args[0] if args else "specs/step_descent.safe"
    grid = safespec.ray.parse_grid(args[1] if len(args) > 1 else "24x24")
    instances = 1
    t1, ref = best(lambda: _native.map_render(spec, grid, use_true, 1))
    for line in ref["summary"].splitlines():
        if "instance(s) each" in line:
            instances = int(line.split("cells, ")[1].split(" instance")[0])
    episodes = grid[0] * grid[1] * instances
    print(f"{spec} {grid[0]}x{grid[1]} {'true' if use_true else 'ensemble'}: {instances} instance(s)/cell, {episodes} episodes; {os.cpu_count()} CPUs")
    print(f"one process, 1 thread : {t1:7.2f} s  ({episodes / t1:8.0f} episodes/s)")
    ta, all_cores = best(lambda: _native.map_render(spec, grid, use_true, None))
    assert all_cores == ref
    print(f"one process, all cores: {ta:7.2f} s  ({episodes / ta:8.0f} episodes/s)  speed-up {t1 / ta:.2f}x")
    t = time.perf_counter()
    ray.init(include_dashboard=False, log_to_driver=False)
    print(f"ray.init              : {time.perf_counter() - t:7.2f} s (not counted below)")
    try:
        safespec.ray.map(spec, grid=(2, 2), shards=2, use_true=use_true)  # warm the workers
        for shards in (2, 4):
            tr, out = best(lambda: safespec.ray.map(spec, grid=grid, shards=shards, use_true=use_true))
            assert out == ref, "ray.map differs from the one-process map"
            print(f"ray, {shards} shards x 1 thread: {tr:7.2f} s  ({episodes / tr:8.0f} episodes/s)  speed-up {t1 / tr:.2f}x over 1 thread, {ta / tr:.2f}x over all cores")
    finally:
        ray.shutdown()
    print("every result byte-identical to the one-process map")


if __name__ == "__main__":
    main()
