#!/usr/bin/env bash
# A Chromium for the browser tests (tests/test_report_html.py), installed when none is found.
#   - this project's machines and CI (root, Debian): Debian's `chromium` package, with apt-get;
#   - a user's machine: Playwright's own build (`python -m playwright install chromium`, downloads it).
# ROBOSMC_CHROMIUM=/path/to/chrome names one explicitly. Usage: tools/ensure_chromium.sh [python]
set -euo pipefail
PY=${1:-python3}
if [ -n "${ROBOSMC_CHROMIUM:-}" ] || command -v chromium >/dev/null 2>&1 || command -v chromium-browser >/dev/null 2>&1; then
    exit 0
fi
if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
    echo "ensure_chromium: installing Debian's chromium (apt-get)" >&2
    apt-get update -qq
    DEBIAN_FRONTEND=noninteractive apt-get install -y -qq chromium >/dev/null
    exit 0
fi
echo "ensure_chromium: no chromium on PATH; installing Playwright's own (python -m playwright install chromium)" >&2
"$PY" -m playwright install chromium
