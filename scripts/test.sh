#!/usr/bin/env bash
# The test command (README): the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -d .venv ] && . .venv/bin/activate
# small matrices: one BLAS thread is faster, and does not fight the other core's work
export OPENBLAS_NUM_THREADS=${OPENBLAS_NUM_THREADS:-1} MKL_NUM_THREADS=${MKL_NUM_THREADS:-1}
python -m pytest -q "$@"
