#!/usr/bin/env bash
# Verify every shipped artifact against its spec; JUnit reports go to target/safespec-junit/.
# Exit status: 0 all hold, 1 a property is violated or unproven, 2 invalid input or tampering.
# Usage: examples/ci/verify.sh [path/to/safespec]
set -u
cd "$(dirname "$0")/../.."
bin="${1:-target/release/safespec}"
mkdir -p target/safespec-junit
status=0
for pair in "specs/egg_curling.safe examples/ci/egg_curling.artifact.json" \
            "specs/cliff_grid.safe examples/ci/cliff_grid.artifact.json"; do
  set -- $pair
  name=$(basename "$1" .safe)
  "$bin" verify "$1" --artifact "$2" --format junit > "target/safespec-junit/$name.xml"
  rc=$?
  echo "safespec verify $1 --artifact $2: exit $rc"
  if [ "$rc" -gt "$status" ]; then status=$rc; fi
done
exit "$status"
