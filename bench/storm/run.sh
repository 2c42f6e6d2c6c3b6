#!/usr/bin/env bash
# Compare safespec with Storm (via stormpy) on QVBS models and generated gridworlds.
# Usage: bench/storm/run.sh [N ...]   (gridworld sizes; default 100 300 1000)
# Three parts, all in this one run: (1) reachable state counts of both tools on every QVBS
# instance of ../shared/benchmarks with at most 10^6 states (states.py); (2) build+check time
# of both on those instances with the properties of their files that safespec supports
# (compare.py --qvbs); (3) whole-process time and peak memory on the issue's 1000 x 1000
# slippery grid (slippery_grid.py) and on the holed gridworlds of bench/gridworld.py.
# QVBS_MAX=N limits parts (1) and (2) to instances of at most N states; QVBS_ONLY=REGEX to the
# instances whose tag ("model/file consts") matches; SKIP_QVBS=1 skips them.
# SAFESPEC_BASELINE=PATH also times an older safespec binary in parts (2) and (3), against the
# same Storm runs (before/after ratios in one run; see compare.py).
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
root="$(cd "$here/../.." && pwd)"
venv="$root/bench/.venv"
if [ ! -x "$venv/bin/python" ]; then
  python3 -m venv "$venv"
fi
"$venv/bin/python" -c "import stormpy" 2>/dev/null || "$venv/bin/pip" install -q stormpy
(cd "$root" && cargo build --release -q -p safespec)
sizes=("${@:-100 300 1000}")
[ $# -eq 0 ] && sizes=(100 300 1000)
tmp="$(mktemp -d)"
q="$root/../shared/benchmarks/qvbs"
models="["
models+="{\"name\":\"consensus.2 K=2\",\"path\":\"$q/consensus/consensus.2.prism\",\"consts\":\"K=2\",\"label\":\"finished\"},"
models+="{\"name\":\"csma.2-2\",\"path\":\"$q/csma/csma.2-2.prism\",\"label\":\"all_delivered\"},"
models+="{\"name\":\"firewire.false delay=3\",\"path\":\"$q/firewire/firewire.false.prism\",\"consts\":\"delay=3,deadline=200\",\"label\":\"done\"},"
models+="{\"name\":\"pacman MAXSTEPS=5\",\"path\":\"$q/pacman/pacman.nm\",\"consts\":\"MAXSTEPS=5\",\"label\":\"Crash\"},"
models+="{\"name\":\"resource-gathering B=200\",\"path\":\"$q/resource-gathering/resource-gathering.pm\",\"consts\":\"B=200,GOLD_TO_COLLECT=15,GEM_TO_COLLECT=15\",\"label\":\"success\"},"
python3 "$here/slippery_grid.py" 1000 "$tmp/slippery1000.prism"
models+="{\"name\":\"slippery grid 1000x1000 (issue 17)\",\"path\":\"$tmp/slippery1000.prism\",\"label\":\"hole\",\"goal\":\"goal\",\"sound_timeout\":120},"
for n in "${sizes[@]}"; do
  python3 "$root/bench/gridworld.py" "$n" "$tmp/grid$n"
  models+="{\"name\":\"gridworld N=$n\",\"path\":\"$tmp/grid$n.prism\",\"label\":\"hole\",\"goal\":\"goal\",\"sound_timeout\":60},"
done
models="${models%,}]"
echo "$models" > "$tmp/models.json"
if [ "${SKIP_QVBS:-0}" != 1 ]; then
  echo "== reachable states, safespec vs Storm"
  "$venv/bin/python" "$here/states.py" "${QVBS_MAX:-1000000}" || true
  echo "== QVBS build+check, safespec vs Storm"
  "$venv/bin/python" "$here/compare.py" --qvbs "${QVBS_MAX:-1000000}"
fi
echo "== gridworlds: whole process, safespec vs Storm"
"$venv/bin/python" "$here/compare.py" "$tmp/models.json"
echo "== constrained-optimal policies (pareto) vs Storm's multi-objective model checking"
"$venv/bin/python" "$here/multi.py"
