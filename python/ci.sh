#!/usr/bin/env bash
# The Python package's CI: format and lint the extension, build it into a fresh virtual
# environment from the registry (debug profile: the workspace's warm debug deps are reused),
# and run pytest. Needs Rust and python3 (with venv) only. Prints how long it took.
#
#   bash python/ci.sh            # from the repo root (or anywhere)
#   SAFESPEC_VENV=DIR            # where to make the venv (default: python/.venv, recreated)
#   CARGO_TARGET_DIR             # honoured (default: the workspace's target/)
set -euo pipefail
start=$(date +%s)
here="$(cd "$(dirname "$0")" && pwd)"
repo="$(dirname "$here")"
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$repo/target}"
venv="${SAFESPEC_VENV:-$here/.venv}"

cargo fmt --manifest-path "$here/Cargo.toml" --check
PYO3_PYTHON="$(command -v python3)" cargo clippy --manifest-path "$here/Cargo.toml" --all-targets -- -D warnings
# The tests compile artifacts with the CLI (a no-op when `cargo test --workspace` built it).
cargo build --manifest-path "$repo/Cargo.toml" -p safespec --bin safespec

rm -rf "$venv"
python3 -m venv "$venv"
"$venv/bin/python" -m pip install --quiet --upgrade pip
# No maturin here: `pip install ./python` gets the build backend from pyproject.toml in an
# isolated build environment, as on a fresh machine.
"$venv/bin/python" -m pip install --quiet numpy gymnasium pytest ray
MATURIN_PEP517_ARGS="--profile dev" "$venv/bin/python" -m pip install --quiet "$here"
(cd "$repo" && "$venv/bin/pytest" -q -p no:cacheprovider "$here/tests")
# The README's Python example, as a user runs it from the repo root.
(cd "$repo" && SAFESPEC_README_OUT="$(mktemp -d)" "$venv/bin/python" "$here/readme_example.py" README.md)
echo "python/ci.sh: ok in $(( $(date +%s) - start )) s"
