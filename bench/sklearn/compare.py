#!/usr/bin/env python3
"""scikit-learn SVC vs `safespec classifier` on smooth 2-D safety boundaries, FN = 0 rules.

Data: points uniform in [-1, 1]^2, unsafe above/outside a smooth boundary (no label noise);
training sets of n points, 100k held-out points per seed, several seeds.

scikit-learn (issue 6's reference set-up): SVC(kernel="rbf", C=10, class_weight={unsafe: 50},
gamma="scale"); a stratified 20 % calibration split is held out; the threshold is the lowest
decision value of any unsafe training or calibration point (safe only if strictly below).
Also shown: the same SVC with safespec's own margin rule applied to its calibration scores
(threshold lowered by the gap between the lowest and the 20th lowest unsafe calibration score),
i.e. both sides under the same FN = 0 threshold rule.

safespec: `classifier train --c-unsafe 500 --c-safe 10` (same costs: C+ = 10 * 50, C- = 10),
default calibration 0.2, its own threshold rule; then `classifier eval` on the held-out set.

Fit times: scikit-learn's SVC.fit in process CPU seconds; safespec's `fit_seconds` (wall clock of
the single-threaded fit: scaling, Nystrom factor, Newton solve, calibration) as recorded in the
model. Usage: bench/sklearn/run.sh [--sizes ...] [--seeds N] [--boundaries ...].
"""
import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np
from sklearn.model_selection import train_test_split
from sklearn.svm import SVC

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
BIN = os.environ.get("SAFESPEC_BIN", os.path.join(ROOT, "target", "release", "safespec"))

BOUNDARIES = {
    "sine": lambda x, y: y > 0.5 * np.sin(3 * x),
    "circle": lambda x, y: x * x + y * y > 0.45,
    "wave": lambda x, y: y > 0.3 * np.cos(5 * x) + 0.2 * x,
}
MARGIN_K = 20  # safespec's default margin rule: k = 20, factor 1
MARGIN_FACTOR = 1.0
# Extra `classifier train` arguments for experiments, e.g. SAFESPEC_TRAIN_ARGS="--gamma 3".
EXTRA = os.environ.get("SAFESPEC_TRAIN_ARGS", "").split()


def make(boundary, n, seed):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1, 1, size=(n, 2))
    return x, BOUNDARIES[boundary](x[:, 0], x[:, 1]).astype(int)


def write_csv(path, x, y):
    with open(path, "w") as f:
        f.write("x,y,label\n")
        for (a, b), u in zip(x.tolist(), y.tolist()):
            f.write(f"{a!r},{b!r},{'unsafe' if u else 'safe'}\n")


def confusion(scores, y, t):
    unsafe_pred = scores >= t
    tp = int(np.sum(unsafe_pred & (y == 1)))
    fp = int(np.sum(unsafe_pred & (y == 0)))
    fn = int(np.sum(~unsafe_pred & (y == 1)))
    return fn, (tp / (tp + fp) if tp + fp else float("nan"))


def sklearn_run(x, y, hx, hy, seed):
    xt, xc, yt, yc = train_test_split(x, y, test_size=0.2, stratify=y, random_state=seed)
    clf = SVC(kernel="rbf", C=10.0, class_weight={1: 50.0}, gamma="scale")
    t0 = time.process_time()
    clf.fit(xt, yt)
    fit = time.process_time() - t0
    st, sc = clf.decision_function(xt), clf.decision_function(xc)
    cal = np.sort(sc[yc == 1])
    base = min(st[yt == 1].min(), cal[0])
    hs = clf.decision_function(hx)
    plain = confusion(hs, hy, base)
    gap = MARGIN_FACTOR * (cal[min(MARGIN_K, len(cal)) - 1] - cal[0])
    margin = confusion(hs, hy, base - gap)
    return fit, plain, margin, int(clf.n_support_.sum())


def safespec_run(tmp, x, y, heldout_csv, seed):
    train_csv = os.path.join(tmp, "train.csv")
    model = os.path.join(tmp, "model.json")
    write_csv(train_csv, x, y)
    cmd = [BIN, "classifier", "train", "--data", train_csv, "--c-unsafe", "500", "--c-safe", "10",
           "--seed", str(seed), "--out", model, "--format", "json"] + EXTRA
    t = subprocess.run(cmd, check=True, capture_output=True, text=True)
    # The fit time comes from `train` (model files hold no timing, so `eval` reports null).
    fit_seconds = json.loads(t.stdout)["fit_seconds"]
    r = subprocess.run([BIN, "classifier", "eval", "--model", model, "--data", heldout_csv, "--format", "json"],
                       capture_output=True, text=True)
    if r.returncode not in (0, 1):
        sys.exit(f"safespec eval failed: {r.stderr}")
    ev = json.loads(r.stdout)
    return fit_seconds, (ev["fn"], ev["precision"] if ev["precision"] is not None else float("nan")), ev


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="500,2000,5000")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--boundaries", default="sine,circle,wave")
    ap.add_argument("--heldout", type=int, default=100_000)
    args = ap.parse_args()
    sizes = [int(s) for s in args.sizes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for b in args.boundaries.split(","):
            held = {}
            for seed in range(args.seeds):
                hx, hy = make(b, args.heldout, 10_000 + seed)
                path = os.path.join(tmp, f"held-{b}-{seed}.csv")
                write_csv(path, hx, hy)
                held[seed] = (hx, hy, path)
            for n in sizes:
                acc = {"sk_fit": [], "sk": [], "skm": [], "ss_fit": [], "ss": [], "ss_bound": []}
                for seed in range(args.seeds):
                    x, y = make(b, n, seed)
                    hx, hy, hpath = held[seed]
                    fit, plain, margin, _ = sklearn_run(x, y, hx, hy, seed)
                    acc["sk_fit"].append(fit)
                    acc["sk"].append(plain)
                    acc["skm"].append(margin)
                    sfit, ours, ev = safespec_run(tmp, x, y, hpath, seed)
                    acc["ss_fit"].append(sfit)
                    acc["ss"].append(ours)
                    acc["ss_bound"].append(ev["certificate"]["calibration_fn_rate_bound_95"])
                rows.append((b, n, acc))
                summarise(b, n, acc)
    print("\nSUMMARY (per boundary and n: seeds with held-out FN = 0, total FN, mean precision, mean fit s)")
    print(f"{'boundary':8} {'n':>5} | {'sklearn plain':>26} | {'sklearn + same rule':>26} | {'safespec':>26} | fit ratio")
    for b, n, acc in rows:
        k = len(acc["sk"])
        def cell(v):
            z = sum(1 for fn, _ in v if fn == 0)
            return f"{z}/{k} FN {sum(fn for fn, _ in v):5d} prec {np.nanmean([p for _, p in v]):.4f}"
        ratio = np.mean(acc["ss_fit"]) / np.mean(acc["sk_fit"])
        print(f"{b:8} {n:5d} | {cell(acc['sk'])} | {cell(acc['skm'])} | {cell(acc['ss'])} | "
              f"{np.mean(acc['ss_fit']):.3f}/{np.mean(acc['sk_fit']):.3f} s = {ratio:.2f}x")


def summarise(b, n, acc):
    line = f"{b} n={n}:"
    for i in range(len(acc["sk"])):
        line += (f" [s{i} sk {acc['sk'][i][0]}/{acc['sk'][i][1]:.3f} {acc['sk_fit'][i]:.3f}s"
                 f" ss {acc['ss'][i][0]}/{acc['ss'][i][1]:.3f} {acc['ss_fit'][i]:.3f}s]")
    print(line, flush=True)


if __name__ == "__main__":
    main()
