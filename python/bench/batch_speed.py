"""Batch is_safe through the Python binding vs the Rust batch call (runtime/examples/batch_file.rs).

    python python/bench/batch_speed.py ARTIFACT [N]

Same query distribution as the Rust example (uniform over the state box and the action range
or label indices; discrete states rounded); the wall time of one ``Runtime.is_safe`` call on
prepared float64 arrays, best of 5.
"""

import sys
import time

import numpy as np

import safespec


def main() -> None:
    path = sys.argv[1]
    n = int(sys.argv[2]) if len(sys.argv) > 2 else 1_000_000
    rt = safespec.Runtime.load(path)
    import json

    art = json.load(open(path))
    rng = np.random.default_rng(1)
    lo = np.array([r["lo"] for r in art["variables"]["states"]])
    hi = np.array([r["hi"] for r in art["variables"]["states"]])
    states = lo + (hi - lo) * rng.random((n, len(lo)))
    labels = rt.action_labels
    if labels:
        states = np.round(states)
        actions = np.floor(rng.random(n) * len(labels))
    else:
        a = art["variables"]["actions"][0]
        actions = a["lo"] + (a["hi"] - a["lo"]) * rng.random(n)
    best = float("inf")
    for _ in range(5):
        t = time.perf_counter()
        out = rt.is_safe(states, actions)
        best = min(best, time.perf_counter() - t)
    print(f"{path}: {n} queries in {best:.4f} s ({best * 1e9 / n:.1f} ns/query), {int(out.sum())} safe")


if __name__ == "__main__":
    main()
