#!/usr/bin/env bash
# Set up a virtual environment with stature and its test tools (idempotent).
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -d .venv ] || "$PY" -m venv .venv
. .venv/bin/activate
python -m pip install --disable-pip-version-check -q --upgrade pip >/dev/null 2>&1 || true
python -m pip install --disable-pip-version-check -q -e ".[test]"
stature models fetch >/dev/null
