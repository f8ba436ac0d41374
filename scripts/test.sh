#!/usr/bin/env bash
# The test command (README): the whole suite.
set -euo pipefail
cd "$(dirname "$0")/.."
[ -d .venv ] && . .venv/bin/activate
python -m pytest -q "$@"
