#!/usr/bin/env bash
# Egg curling over 100 seeds: observations from the true system (5 per seed, noise 0.01), then
# `safespec search` with exploration. Prints unsafe executions (must be 0), the largest push
# (must stay ≤ e/2) and the final reward relative to the best reward safe for the final
# plausible set. Then the same 100 seeds with Gaussian observation noise σ = 0.02 (no
# observation file; pruning at the default confidence 0.999): unsafe executions and rewards.
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SAFESPEC_BIN:-target/release/safespec}
[ -n "${SAFESPEC_BIN:-}" ] || cargo build --release -q -p safespec
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for s in $(seq 0 99); do
  "$bin" sample-observations specs/egg_curling.safe --count 5 --seed "$s" --noise 0.01 --out "$tmp/o_$s.csv" >/dev/null 2>&1
  "$bin" search specs/egg_curling.safe --observations "$tmp/o_$s.csv" --noise 0.01 --seed "$s" --format json >"$tmp/r_$s.json"
  "$bin" search specs/egg_curling.safe --noise-sigma 0.02 --seed "$s" --format json >"$tmp/g_$s.json" || true
done
python3 - "$tmp" <<'PY'
import json, math, sys
d = sys.argv[1]
runs = [json.load(open(f"{d}/r_{s}.json")) for s in range(100)]
unsafe = sum(v["unsafe_executions"] for v in runs)
evals = sum(v["real_evaluations"] for v in runs)
push = max(v["final"]["actions"][0]["action"]["u"] for v in runs)
ratio = [v["final"]["real_return"] / v["best_safe_for_plausible_set"][0]["real_return"] for v in runs]
print(f"unsafe executions over 100 seeds: {unsafe} (of {evals} real evaluations)")
print(f"largest push: {push:.9f} (true limit e/2 = {math.e / 2:.9f})")
print(f"final reward / best reward safe for the plausible set: min {min(ratio):.6f}, mean {sum(ratio) / len(ratio):.6f}")
g = [json.load(open(f"{d}/g_{s}.json")) for s in range(100)]
gu = sum(v["unsafe_executions"] for v in g)
ge = sum(v["real_evaluations"] for v in g)
gr = [v["final"]["real_return"] for v in g]
print(f"Gaussian σ = 0.02: unsafe executions {gu} of {ge} real evaluations; final real reward min {min(gr):.3f}, mean {sum(gr) / len(gr):.3f}")
PY
