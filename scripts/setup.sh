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

# --- web app browser test (issue 4): Debian's chromium for tests/test_web_browser.py -------------
# Installed only when missing and when we are root (CI is); never `playwright install`.
if [ ! -x /usr/bin/chromium ]; then
  if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "setup: installing chromium for the browser test" >&2
    apt-get update -qq >/dev/null && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
  else
    echo "setup: /usr/bin/chromium is missing (as root: apt-get update && apt-get install -y chromium)" >&2
  fi
fi
# --- end web app browser test -------------------------------------------------------------------
