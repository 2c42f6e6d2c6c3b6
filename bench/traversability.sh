#!/usr/bin/env bash
# Adaptive traversability (specs/traversability.safe): shielded vs plain Q-learning on the same
# seeds. Prints, per seed and shield setting, the unsafe events executed during learning (with
# the shield on they should be 0; each one is also split into "after an approved choice" and
# "after a fallback"), the shield's fallbacks (to a pending verified plan / to the declared
# backup), the wall time, the shield's decisions per second of wall time (learning and held-out
# runs together, so a lower bound on the shield's own rate), and the held-out comparison
# (learned policy vs the spec's fixed rule).
# Usage: bench/traversability.sh [EPISODES] [SEEDS...]   (default: 60, seeds 1 2 3)
# SAFESPEC_SPEC=FILE runs another spec (e.g. one with `verdict scenario eps … confidence …`).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=${SAFESPEC_BIN:-target/release/safespec}
[ -n "${SAFESPEC_BIN:-}" ] || cargo build --release -q -p safespec
episodes=${1:-60}
shift || true
seeds=${*:-1 2 3}
spec=${SAFESPEC_SPEC:-specs/traversability.safe}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for s in $seeds; do
  for sh in off on; do
    start=$(date +%s.%N)
    "$bin" train "$spec" --episodes "$episodes" --shield "$sh" --seed "$s" --format json >"$tmp/$sh-$s.json" || true
    end=$(date +%s.%N)
    echo "$end - $start" | bc >"$tmp/$sh-$s.time"
  done
done
python3 - "$tmp" $seeds <<'PY'
import json, sys
d, seeds = sys.argv[1], sys.argv[2:]
print(f"{'seed':>4} {'shield':>6} {'unsafe':>6} {'approved':>8} {'fallback':>8} {'fb plan/backup':>14} {'wall s':>7} {'dec/s':>7}  held-out learned (finished, mean |pitch| deg, changes, energy J) | rule")
for s in seeds:
    for sh in ["off", "on"]:
        r = json.load(open(f"{d}/{sh}-{s}.json"))
        t = float(open(f"{d}/{sh}-{s}.time").read())
        st, c = r["shield_stats"], r["comparison"]
        l, u = c["learned"], c["rule"]
        fmt = lambda m: f"{m['finished']}/{len(r['heldout'])} {m['mean_abs_pitch_deg']:.1f} {m['mean_config_changes']:.1f} {m['mean_energy_j']:.0f}"
        fb = f"{st['fallback_plan']}/{st['fallback_backup']}"
        print(f"{s:>4} {sh:>6} {r['unsafe_events']:>6} {st['unsafe_after_approved']:>8} {st['unsafe_after_fallback']:>8} {fb:>14} {t:>7.1f} {st['decisions'] / max(t, 1e-9):>7.0f}  {fmt(l)} | {fmt(u)}")
PY
