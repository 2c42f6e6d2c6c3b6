#!/usr/bin/env python3
"""SafeOpt vs safespec on the 1-D egg-curling problem, in one invocation.

Formulation (SafeOpt side, as measured in issue 7): GP over ln u on a 1000-point grid, x0 = 2,
true p = 2, constraint x' > 0.05, reward 1/x', safe seed u = 0.2, 30 evaluations.
safespec's spec is the same problem shifted by 0.05: x0 = 1.95, unsafe x' < 0, reward
1/(x' + 0.05), initial policy u = 0.2, at most 10 real evaluations.

Prints, per noise level, the best reward and the unsafe evaluations of both, and the CPU-time
ratio. Usage: bench/safeopt/run.sh (creates the venv and builds safespec in release mode).
"""
import json
import math
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.path.join(ROOT, "target", "release", "safespec")
P_TRUE = 2.0


def egg_step(x0, u, rng, sigma):
    d = max(0.0, math.log(P_TRUE * u))
    return x0 - d + (rng.uniform(-sigma, sigma) if sigma > 0 else 0.0)


def run_safeopt(sigma, seed, budget=30):
    import collections
    import collections.abc

    # safeopt 0.16 (the PyPI release) still imports collections.Sequence, gone since 3.10.
    collections.Sequence = collections.abc.Sequence
    # …and np.float / np.int, gone since numpy 1.24.
    np.float = float
    np.int = int
    import GPy
    import safeopt

    rng = np.random.default_rng(seed)
    x0 = 2.0
    bounds = [(math.log(0.1), math.log(100.0))]
    grid = safeopt.linearly_spaced_combinations(bounds, 1000)

    def f(lnu):
        xn = egg_step(x0, math.exp(float(lnu)), rng, sigma)
        reward = 1.0 / xn if xn > 0 else 0.0
        return reward, xn - 0.05, xn

    noise_var = max(sigma, 1e-3) ** 2
    s0 = np.array([[math.log(0.2)]])
    r, c, _ = f(s0[0, 0])
    k1 = GPy.kern.RBF(input_dim=1, variance=25.0, lengthscale=1.0)
    k2 = GPy.kern.RBF(input_dim=1, variance=1.0, lengthscale=1.0)
    gp1 = GPy.models.GPRegression(s0, np.array([[r]]), k1, noise_var=noise_var)
    gp2 = GPy.models.GPRegression(s0, np.array([[c]]), k2, noise_var=noise_var)
    opt = safeopt.SafeOpt([gp1, gp2], grid, fmin=[-np.inf, 0.0], beta=2.0)
    best, unsafe = r, 0
    t = time.process_time()
    for _ in range(budget):
        x = opt.optimize()
        r, c, xn = f(x[0])
        if c <= 0:
            unsafe += 1
        else:
            best = max(best, r)
        opt.add_new_data_point(x, [r, c])
    return best, unsafe, time.process_time() - t


def run_safespec(sigma, seed):
    src = open(os.path.join(ROOT, "specs", "egg_curling.safe")).read()
    noise = max(sigma, 1e-6)
    src = src.replace("start { x = 1 }", "start { x = 1.95 }")
    src = src.replace("state x: real in [0, 2] init 1", "state x: real in [0, 2] init 1.95")
    src = src.replace("observation_noise 0.01", f"observation_noise {noise}")
    src = src.replace("theta th0 = -2, th1 = 0", f"theta th0 = {math.log(0.2)}, th1 = 0")
    with tempfile.NamedTemporaryFile("w", suffix=".safe", delete=False) as fh:
        fh.write(src)
        spec = fh.name
    t = time.process_time()
    start = time.perf_counter()
    out = subprocess.run(
        [BIN, "search", spec, "--iterations", "10", "--noise", str(sigma), "--seed", str(seed), "--format", "json"],
        capture_output=True, text=True,
    )
    wall = time.perf_counter() - start
    os.unlink(spec)
    if out.returncode != 0:
        sys.exit(f"safespec failed: {out.stderr}")
    v = json.loads(out.stdout)
    return v["final"]["real_return"], v["unsafe_executions"], v["real_evaluations"], wall


def main():
    print(f"{'noise':>6} {'seed':>4} | {'SafeOpt best':>12} {'unsafe':>6} {'cpu s':>7} | {'safespec best':>13} {'unsafe':>6} {'evals':>5} {'s':>7} | time ratio (safespec wall / SafeOpt CPU)")
    for sigma in (0.0, 0.02):
        for seed in range(int(os.environ.get("SEEDS", "1"))):
            so_best, so_unsafe, so_t = run_safeopt(sigma, seed)
            ss_best, ss_unsafe, ss_evals, ss_t = run_safespec(sigma, seed)
            print(f"{sigma:>6} {seed:>4} | {so_best:>12.3f} {so_unsafe:>6} {so_t:>7.2f} | {ss_best:>13.3f} {ss_unsafe:>6} {ss_evals:>5} {ss_t:>7.3f} | {ss_t / max(so_t, 1e-9):.4f}")


if __name__ == "__main__":
    main()
