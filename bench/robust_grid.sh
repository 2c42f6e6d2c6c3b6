#!/bin/sh
# Speed of uncoupled robust checking (issue 18, d6): in one run, `verify --robust uncoupled`
# on a parametric grid of W x H states (default 1000 x 1000 = 10^6) against `verify` of the
# same grid with the parameter fixed at its true value (a plain MDP), both release builds,
# each timed end to end (build + check) and best of REPEAT runs; prints the ratio (target
# <= 2). Usage: bench/robust_grid.sh [W] [H] [REPEAT]. Needs about 2 GB of memory at 10^6.
set -eu
cd "$(dirname "$0")/.."
W=${1:-1000}
H=${2:-1000}
REPEAT=${3:-3}
cargo build -q --release --bin safespec
BIN=${CARGO_TARGET_DIR:-target}/release/safespec
DIR=$(mktemp -d)
trap 'rm -rf "$DIR"' EXIT

# The grid: moving up or right, the move slips to the other direction with probability slip;
# a wall of holes at x = W/2 below y = H/20 is unsafe, the far corner is the goal (about
# 0.975 W H reachable states).
grid() {
  cat <<SPEC
spec robust_grid_bench
const W = $W
const H = $H
$1
state x: int in [0, W - 1] init 0
state y: int in [0, H - 1] init 0
action up, right

formula done = fell | home

transitions {
  [up] !done -> 1 - slip: (y' = min(y + 1, H - 1)) + slip: (x' = min(x + 1, W - 1))
  [right] !done -> 1 - slip: (x' = min(x + 1, W - 1)) + slip: (y' = min(y + 1, H - 1))
  [] done -> true
}

unsafe fell: x == W / 2 & y < H / 20
goal home: x == W - 1 & y == H - 1

verify {
  avoid: Pmin(F unsafe) <= 0.5
  arrive: Pmax(!unsafe U goal) >= 0.5
}
SPEC
}
grid "param slip: real in [0.05, 0.15] true 0.1" > "$DIR/robust.safe"
grid "const slip = 0.1" > "$DIR/plain.safe"

best() {
  b=""
  i=0
  while [ "$i" -lt "$REPEAT" ]; do
    t0=$(date +%s.%N)
    "$BIN" verify "$@" > "$DIR/out.txt" 2>&1 || true
    t1=$(date +%s.%N)
    t=$(echo "$t1 - $t0" | bc -l)
    if [ -z "$b" ] || [ "$(echo "$t < $b" | bc -l)" = 1 ]; then b=$t; fi
    i=$((i + 1))
  done
  echo "$b"
}

plain=$(best "$DIR/plain.safe" --max-states 4000000)
sed 's/^/  plain:  /' "$DIR/out.txt"
robust=$(best "$DIR/robust.safe" --robust uncoupled --max-states 4000000)
sed 's/^/  robust: /' "$DIR/out.txt"
printf 'grid %s x %s: plain verify %.3f s, robust (uncoupled) verify %.3f s, ratio %.2f (target <= 2)\n' \
  "$W" "$H" "$plain" "$robust" "$(echo "$robust / $plain" | bc -l)"
