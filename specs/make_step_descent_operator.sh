#!/usr/bin/env bash
# Regenerate specs/step_descent_operator.csv: the "operator" trajectories that seed
# `safespec learn specs/step_descent.safe` (seed 5.2.3, Algorithm 1 line 1).
#
# An experienced operator drives the robot down a few steps, each at a fixed front-flipper
# angle; one descent of a step of height H visits the drop heights 0, 0.05, ..., H. The operator
# knows what is safe, so every visited (h, a) must be safe on the real system: this script takes
# the cells from `safespec map --true` (the simulator at the parameters' true values, the
# benchmark's "real" system) and refuses to write the file if any chosen cell is unsafe.
#
# Usage: specs/make_step_descent_operator.sh [path/to/safespec]   (default: cargo run --release)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [ $# -ge 1 ]; then bin=("$1"); else bin=(cargo run --quiet --release --manifest-path "$here/../Cargo.toml" --); fi
# Descents: "angle:max_height" (the map grid has 0.05 m heights and 0.25 rad angles).
descents="-0.5:0.2 0.5:0.35 1:0.5 1.25:0.45"
map="$(mktemp)"
trap 'rm -f "$map" "$map.out"' EXIT
"${bin[@]}" map "$here/step_descent.safe" --true --grid 15x11 --format csv --out "$map" > /dev/null
awk -F, -v descents="$descents" '
  BEGIN { n = split(descents, d, " "); for (i = 1; i <= n; i++) { split(d[i], p, ":"); top[p[1] + 0] = p[2] + 0; name[p[1] + 0] = "t" i } }
  NR == 1 { next }
  { h = $1 + 0; a = $2 + 0
    if ((a in top) && h <= top[a] + 1e-9) {
      if ($3 != "true") { printf "cell h=%s a=%s is unsafe on the real system\n", $1, $2 > "/dev/stderr"; bad = 1 }
      rows[name[a]] = rows[name[a]] sprintf("%s,%s,%s\n", name[a], $1, $2)
    } }
  END { if (bad) exit 1
        print "# Operator descents for specs/step_descent.safe (made by specs/make_step_descent_operator.sh)."
        print "trajectory,h,a"
        for (i = 1; i <= n; i++) printf "%s", rows["t" i] }
' "$map" > "$map.out"
mv "$map.out" "$here/step_descent_operator.csv"
echo "wrote $here/step_descent_operator.csv ($(grep -c '^t' "$here/step_descent_operator.csv") points)" >&2
