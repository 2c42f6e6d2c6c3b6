#!/usr/bin/env bash
# scikit-learn SVC (libsvm) vs `safespec classifier` with FN = 0 thresholds, in one invocation.
# Creates bench/.venv with scikit-learn on first use (shared with the other bench scripts).
# Usage: bench/sklearn/run.sh [--sizes 500,2000,5000] [--seeds 5] [--boundaries sine,circle,wave]
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ ! -x bench/.venv/bin/python ]; then
  python3 -m venv bench/.venv
fi
if ! bench/.venv/bin/python -c "import sklearn" 2>/dev/null; then
  bench/.venv/bin/pip install -q scikit-learn
fi
if [ -z "${SAFESPEC_BIN:-}" ]; then
  cargo build --release -q -p safespec
fi
bench/.venv/bin/python bench/sklearn/compare.py "$@"
