#!/usr/bin/env bash
# Verify every shipped artifact against its spec; JUnit reports go to target/safespec-junit/.
# Exit status: 0 all hold, 1 a property is violated or unproven, 2 invalid input or tampering.
# Usage: examples/ci/verify.sh [path/to/safespec]
#
# Signing (only what passed the gate reaches the robot):
#   SAFESPEC_SIGNING_KEY  the contents of a secret key file (`safespec keygen --out DIR` writes
#                         DIR/safespec.key; store it as a CI secret). When set, each artifact
#                         whose verdict is `holds` gets a detached signature ARTIFACT.sig; a
#                         violated or unproven one gets none (and loses a stale one).
#   SAFESPEC_TRUSTED_KEY  path of a public key file (DIR/safespec.pub). When set, each artifact
#                         must carry a valid ARTIFACT.sig by that key (checked after signing, so
#                         with both set this re-checks what was just signed); missing or forged
#                         signatures are exit 2.
set -u
cd "$(dirname "$0")/../.."
bin="${1:-target/release/safespec}"
mkdir -p target/safespec-junit
sign=()
if [ -n "${SAFESPEC_SIGNING_KEY:-}" ]; then
  key_file=$(mktemp)  # mode 0600; removed on exit
  trap 'rm -f "$key_file"' EXIT
  printf '%s\n' "$SAFESPEC_SIGNING_KEY" > "$key_file"
  sign=(--sign "$key_file")
fi
status=0
for pair in "specs/egg_curling.safe examples/ci/egg_curling.artifact.json" \
            "specs/cliff_grid.safe examples/ci/cliff_grid.artifact.json"; do
  set -- $pair
  name=$(basename "$1" .safe)
  "$bin" verify "$1" --artifact "$2" --format junit ${sign[@]+"${sign[@]}"} > "target/safespec-junit/$name.xml"
  rc=$?
  echo "safespec verify $1 --artifact $2: exit $rc"
  if [ "$rc" -eq 0 ] && [ -n "${SAFESPEC_TRUSTED_KEY:-}" ]; then
    "$bin" verify "$1" --artifact "$2" --trusted-key "$SAFESPEC_TRUSTED_KEY" > /dev/null
    rc=$?
    echo "safespec verify $1 --artifact $2 --trusted-key $SAFESPEC_TRUSTED_KEY: exit $rc"
  fi
  if [ "$rc" -gt "$status" ]; then status=$rc; fi
done
exit "$status"
