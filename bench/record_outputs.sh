#!/usr/bin/env bash
# Record the outputs of every command on every shipped spec (and of the benchmark scripts) into
# a directory, one file per command holding its exit code, stdout and stderr, with timing fields
# removed. Run it before and after a refactoring and diff the two directories: every recorded
# output must be byte-identical.
#
# Usage: bench/record_outputs.sh OUT_DIR [--quick] [BINARY]
#   --quick   skip the slow parts (physics-scene run/learn, search_seeds.sh, traversability.sh)
#   BINARY    the safespec binary (default: builds and uses target/release/safespec)
# Compare:   diff -r before/ after/
# Do not run two recordings at once: they share target/record_outputs_obs.csv.
set -uo pipefail
cd "$(dirname "$0")/.."
out=${1:?usage: bench/record_outputs.sh OUT_DIR [--quick] [BINARY]}
shift
quick=0
if [ "${1:-}" = "--quick" ]; then quick=1; shift; fi
bin=${1:-}
if [ -z "$bin" ]; then
  cargo build --release -q -p safespec || exit 2
  bin=target/release/safespec
fi
mkdir -p "$out"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
qvbs=../shared/benchmarks/qvbs

# Drop what legitimately changes between runs: wall times and the temporary directory.
normalise() {
  sed -E \
    -e 's/\(([0-9]+\.[0-9]+) s\)$/(TIME s)/' \
    -e 's/^(build|property [^:]*): [0-9.]+ ms$/\1: TIME ms/' \
    -e 's/"(fit_seconds|wall_s)": [0-9.eE+-]+/"\1": TIME/g' \
    -e 's/learn \[ *[0-9.]+ s\]/learn [TIME s]/' \
    -e 's/done in [0-9.]+ s/done in TIME s/' \
    -e "s#$tmp#TMP#g"
}

# rec NAME CMD...: run CMD, store exit code, stdout and stderr as OUT_DIR/NAME.
rec() {
  local name=$1
  shift
  "$@" >"$tmp/stdout" 2>"$tmp/stderr"
  local rc=$?
  {
    echo "\$ $*" | sed "s#$bin#safespec#g" | normalise
    echo "exit: $rc"
    echo "--- stdout"
    normalise <"$tmp/stdout"
    echo "--- stderr"
    normalise <"$tmp/stderr"
  } >"$out/$name.txt"
}

# recfile NAME FILE: store a file the previous command wrote.
recfile() {
  if [ -f "$2" ]; then normalise <"$2" >"$out/$1"; else echo "missing" >"$out/$1"; fi
}

discrete="egg_table cliff_grid"
continuous="egg_curling"
for s in egg_table cliff_grid egg_curling step_descent traversability; do
  rec "check.$s" "$bin" check "specs/$s.safe"
  rec "check-json.$s" "$bin" check --error-format json "specs/$s.safe"
  rec "fmt.$s" "$bin" fmt --check "specs/$s.safe"
done
for g in tests/golden/*.safe; do
  rec "check.golden.$(basename "$g" .safe)" "$bin" check "$g"
done
for s in $discrete; do
  rec "verify.$s" "$bin" verify "specs/$s.safe"
  rec "verify-json.$s" "$bin" verify "specs/$s.safe" --format json
  rec "verify-shield.$s" "$bin" verify "specs/$s.safe" --policy shield --format json
  rec "classes.$s" "$bin" classes "specs/$s.safe"
  rec "classes-json.$s" "$bin" classes "specs/$s.safe" --format json
  rec "run.$s" "$bin" run "specs/$s.safe"
  rec "run-json.$s" "$bin" run "specs/$s.safe" --format json --out "$tmp/run-$s"
  for f in report.json artifact.json; do recfile "run-out.$s.$f" "$tmp/run-$s/$f"; done
  rec "compile.$s" "$bin" compile "specs/$s.safe" --out "$tmp/$s.artifact.json"
  recfile "compile-out.$s.json" "$tmp/$s.artifact.json"
  rec "gate.$s" "$bin" verify "specs/$s.safe" --artifact "$tmp/$s.artifact.json" --format json
done
for s in $continuous; do
  rec "run.$s" "$bin" run "specs/$s.safe"
  rec "run-json.$s" "$bin" run "specs/$s.safe" --format json --out "$tmp/run-$s"
  for f in report.json artifact.json policy.json safe_actions.svg; do recfile "run-out.$s.$f" "$tmp/run-$s/$f"; done
  rec "compile.$s" "$bin" compile "specs/$s.safe" --out "$tmp/$s.artifact.json"
  recfile "compile-out.$s.json" "$tmp/$s.artifact.json"
  rec "gate.$s" "$bin" verify "specs/$s.safe" --artifact "$tmp/$s.artifact.json" --format json
  rec "gate-text.$s" "$bin" verify "specs/$s.safe" --artifact "$tmp/$s.artifact.json"
  rec "gate-falsify.$s" "$bin" verify "specs/$s.safe" --artifact "$tmp/$s.artifact.json" --falsify 64 --format json
  rec "simulate.$s" "$bin" simulate "specs/$s.safe" --state x=1 --action u=0.5 --format json
  rec "simulate-text.$s" "$bin" simulate "specs/$s.safe" --state x=1 --action u=0.25
  rec "safe-actions.$s" "$bin" safe-actions "specs/$s.safe" --state x=1 --format json
  rec "safe-actions-near.$s" "$bin" safe-actions "specs/$s.safe" --state x=1 --near u=5
  rec "sample-observations.$s" "$bin" sample-observations "specs/$s.safe" --count 5 --seed 3 --noise 0.01 --out "$tmp/obs.csv"
  recfile "sample-observations-out.$s.csv" "$tmp/obs.csv"
  rec "prune.$s" "$bin" prune "specs/$s.safe" --observations "$tmp/obs.csv" --format json
  rec "search.$s" "$bin" search "specs/$s.safe" --observations "$tmp/obs.csv" --noise 0.01 --seed 3 --format json
  rec "search-text.$s" "$bin" search "specs/$s.safe" --seed 1
  # The observation file's path is recorded in the artifact (and so in its hash): use a fixed one.
  cp "$tmp/obs.csv" target/record_outputs_obs.csv
  rec "compile-obs.$s" "$bin" compile "specs/$s.safe" --observations target/record_outputs_obs.csv --out "$tmp/$s.obs.artifact.json"
  recfile "compile-obs-out.$s.json" "$tmp/$s.obs.artifact.json"
done
for a in egg_curling cliff_grid; do
  rec "gate-shipped.$a" "$bin" verify "specs/$a.safe" --artifact "examples/ci/$a.artifact.json" --format junit
done
rec "map.step_descent" "$bin" map specs/step_descent.safe --grid 4x3 --true --format json
rec "import.pacman" "$bin" import "$qvbs/pacman/pacman.nm" --const MAXSTEPS=5
# The QVBS corpus values (the CLI test's instances).
rec "qvbs.pacman" "$bin" verify --prism "$qvbs/pacman/pacman.nm" --const MAXSTEPS=5 --label Crash --format json
rec "qvbs.consensus" "$bin" verify --prism "$qvbs/consensus/consensus.2.prism" --const K=2 --label finished --format json
rec "qvbs.csma" "$bin" verify --prism "$qvbs/csma/csma.2-2.prism" --label all_delivered --format json
rec "qvbs.resource" "$bin" verify --prism "$qvbs/resource-gathering/resource-gathering.pm" \
  --const B=200,GOLD_TO_COLLECT=15,GEM_TO_COLLECT=15 --label success --format json
rec "qvbs.firewire" "$bin" verify --prism "$qvbs/firewire/firewire.false.prism" --const delay=3,deadline=200 --label done --format json
python3 bench/gridworld.py 20 "$tmp/g20" >/dev/null 2>&1 &&
  rec "gridworld20" "$bin" verify --prism "$tmp/g20.prism" --label hole --goal goal --format json
# Classifier on labelled data drawn from the egg-curling ensemble.
"$bin" map specs/step_descent.safe --grid 5x4 --true --out "$tmp/map.csv" >/dev/null 2>&1
rec "classifier-train" "$bin" classifier train --data "$tmp/map.csv" --out "$tmp/model.json" --format json
recfile "classifier-model.json" "$tmp/model.json"
rec "classifier-eval" "$bin" classifier eval --model "$tmp/model.json" --data "$tmp/map.csv" --format json

if [ "$quick" = 0 ]; then
  rec "run-json.step_descent" "$bin" run specs/step_descent.safe --format json --learn-iterations 1 --gate-grid 4
  rec "learn.step_descent" "$bin" learn specs/step_descent.safe --real specs/step_descent_operator.csv --iterations 1 --format json
  rec "train.traversability" "$bin" train specs/traversability.safe --episodes 20 --shield on --seed 3 --format json
  rec "bench.search_seeds" env SAFESPEC_BIN="$bin" bench/search_seeds.sh
  rec "bench.traversability" env SAFESPEC_BIN="$bin" bash -c "bench/traversability.sh 60 3 | sed -E 's/ +[0-9]+\.[0-9]  / TIME  /'"
fi
echo "recorded $(ls "$out" | wc -l) outputs in $out"
