#!/usr/bin/env python3
"""SafeOpt vs safespec on the 1-D egg-curling problem, noise-free and with Gaussian noise, in one
invocation.

Formulation (SafeOpt side, as measured in issue 7): GP over ln u on a 1000-point grid, x0 = 2,
true p = 2, constraint x' > 0.05, reward 1/x', safe seed u = 0.2. safespec's spec is the same
problem shifted by 0.05: x0 = 1.95, unsafe x' < 0, reward 1/(x' + 0.05), initial policy u = 0.2.

Noise: observed x' = true x' + N(0, σ²), σ ∈ {0, 0.02}, for both. Both learn only from the noisy
observations; rewards and unsafe counts are scored on the *true* (noise-free) x' — a noisy
reading of 1/x' would reward lucky noise, and an egg that fell fell whatever was measured.

SafeOpt figures per run: `best` = the best true reward among its truly safe evaluations (an
oracle's pick, the most favourable reading for SafeOpt), `rec` = the true reward of the point it
recommends at the end (`get_maximum`), `unsafe` = evaluations whose true x' broke the constraint.
safespec: `final` = the true reward of its final policy (proven safe for the final plausible
set; at σ > 0 with confidence --confidence, default 0.999), `unsafe` = real executions that ended
unsafe, `evals` = real executions (≤ 10).

Env: SEEDS (default 5), BUDGETS (SafeOpt evaluation budgets, default "10 30"), SIGMAS
(default "0 0.02"). Usage: bench/safeopt/run.sh
"""
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))
P_TRUE = 2.0


def true_next(x0, u):
    return x0 - max(0.0, math.log(P_TRUE * u))


def run_safeopt(sigma, seed, budget):
    import collections
    import collections.abc

    # safeopt 0.16 (the PyPI release) still imports collections.Sequence, gone since 3.10.
    collections.Sequence = collections.abc.Sequence
    # …and np.float / np.int, gone since numpy 1.24.
    np.float = float
    np.int = int
    np.bool = bool
    import GPy
    import safeopt

    rng = np.random.default_rng(seed)
    x0 = 2.0
    bounds = [(math.log(0.1), math.log(100.0))]
    grid = safeopt.linearly_spaced_combinations(bounds, 1000)

    def f(lnu):
        xt = true_next(x0, math.exp(float(lnu)))
        xn = xt + (rng.normal(0.0, sigma) if sigma > 0 else 0.0)
        reward_seen = 1.0 / xn if xn > 0 else 0.0
        reward_true = 1.0 / xt if xt > 0 else 0.0
        return reward_seen, xn - 0.05, reward_true, xt - 0.05

    noise_var = max(sigma, 1e-3) ** 2
    s0 = np.array([[math.log(0.2)]])
    r, c, rt, _ = f(s0[0, 0])
    k1 = GPy.kern.RBF(input_dim=1, variance=25.0, lengthscale=1.0)
    k2 = GPy.kern.RBF(input_dim=1, variance=1.0, lengthscale=1.0)
    gp1 = GPy.models.GPRegression(s0, np.array([[r]]), k1, noise_var=noise_var)
    gp2 = GPy.models.GPRegression(s0, np.array([[c]]), k2, noise_var=noise_var)
    opt = safeopt.SafeOpt([gp1, gp2], grid, fmin=[-np.inf, 0.0], beta=2.0)
    best, unsafe = rt, 0
    t = time.process_time()
    for _ in range(budget):
        x = opt.optimize()
        r, c, rt, ct = f(x[0])
        if ct < 0:
            unsafe += 1
        else:
            best = max(best, rt)
        opt.add_new_data_point(x, [r, c])
    xr, _ = opt.get_maximum()
    xt = true_next(x0, math.exp(float(np.asarray(xr).ravel()[0])))
    rec = 1.0 / xt if xt >= 0.05 else 0.0
    return best, rec, unsafe, time.process_time() - t


def run_safespec(sigma, seed):
    src = open(os.path.join(ROOT, "specs", "egg_curling.safe")).read()
    src = src.replace("start { x = 1 }", "start { x = 1.95 }")
    src = src.replace("state x: real in [0, 2] init 1", "state x: real in [0, 2] init 1.95")
    src = src.replace("observation_noise 0.01", "observation_noise 0")
    src = src.replace("theta th0 = -2, th1 = 0", f"theta th0 = {math.log(0.2)}, th1 = 0")
    with tempfile.NamedTemporaryFile("w", suffix=".safe", delete=False) as fh:
        fh.write(src)
        spec = fh.name
    args = [BIN, "search", spec, "--iterations", "10", "--seed", str(seed), "--format", "json"]
    if sigma > 0:
        args += ["--noise-sigma", str(sigma)]
    t0 = os.times()
    out = subprocess.run(args, capture_output=True, text=True)
    t1 = os.times()
    os.unlink(spec)
    if out.returncode not in (0, 1):
        sys.exit(f"safespec failed: {out.stderr}")
    v = json.loads(out.stdout)
    cpu = (t1.children_user - t0.children_user) + (t1.children_system - t0.children_system)
    return v["final"]["real_return"], v["unsafe_executions"], v["real_evaluations"], cpu


def main():
    seeds = int(os.environ.get("SEEDS", "5"))
    budgets = [int(b) for b in os.environ.get("BUDGETS", "10 30").split()]
    sigmas = [float(s) for s in os.environ.get("SIGMAS", "0 0.02").split()]
    for sigma in sigmas:
        print(f"== observation noise σ = {sigma} (Gaussian), {seeds} seeds ==")
        ss = [run_safespec(sigma, s) for s in range(seeds)]
        ss_mean = statistics.mean(r[0] for r in ss)
        print(f"safespec   10 iterations: final reward mean {ss_mean:.3f} (min {min(r[0] for r in ss):.3f}), "
              f"unsafe {sum(r[1] for r in ss)} of {sum(r[2] for r in ss)} real evaluations, "
              f"CPU {statistics.mean(r[3] for r in ss) * 1000:.1f} ms/run")
        for budget in budgets:
            so = [run_safeopt(sigma, s, budget) for s in range(seeds)]
            best = statistics.mean(r[0] for r in so)
            rec = statistics.mean(r[1] for r in so)
            print(f"SafeOpt {budget:>3} evaluations: best safe reward mean {best:.3f}, recommended {rec:.3f}, "
                  f"unsafe {sum(r[2] for r in so)} of {budget * seeds} evaluations, CPU {statistics.mean(r[3] for r in so):.2f} s/run; "
                  f"ratio safespec/SafeOpt(best) {ss_mean / best:.3f}")
        sys.stdout.flush()


if __name__ == "__main__":
    main()
