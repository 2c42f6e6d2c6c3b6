#!/usr/bin/env bash
# SafeOpt vs safespec on egg curling at σ = 0 and σ = 0.02 (Gaussian observation noise).
# Creates bench/.venv (numpy<2, GPy, safeopt) on first use. Env: SEEDS, BUDGETS, SIGMAS (see
# compare.py).
set -euo pipefail
cd "$(dirname "$0")/../.."
if [ ! -x bench/.venv/bin/python ] || ! bench/.venv/bin/python -c "import GPy" 2>/dev/null || [ ! -d bench/.venv/lib/python3.11/site-packages/safeopt ]; then
  python3 -m venv bench/.venv
  # safeopt's metadata drags in an ancient matplotlib; install compatible wheels first.
  bench/.venv/bin/pip install -q "numpy<2" "scipy<1.14" "matplotlib<3.9" GPy
  bench/.venv/bin/pip install -q --no-deps safeopt
fi
cargo build --release -q -p safespec
bench/.venv/bin/python bench/safeopt/compare.py
