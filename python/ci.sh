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
# The fresh-machine check: in the new venv only `pip install ./python` (the build backend,
# maturin, comes from pyproject.toml in pip's isolated build environment; numpy and gymnasium
# are the package's dependencies), then the README's Python example from the repo root.
MATURIN_PEP517_ARGS="--profile dev" "$venv/bin/python" -m pip install --quiet "$here"
(cd "$repo" && SAFESPEC_README_OUT="$(mktemp -d)" "$venv/bin/python" "$here/readme_example.py" README.md)
# Then the test tools and ray, and the tests.
"$venv/bin/python" -m pip install --quiet pytest ray
(cd "$repo" && "$venv/bin/pytest" -q -p no:cacheprovider "$here/tests")
echo "python/ci.sh: ok in $(( $(date +%s) - start )) s"
