#!/usr/bin/env bash
# Run the test suite (pytest; extra args passed on: options, or test files to run only those).
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$root"
exec "$venv/bin/python" -m pytest "$@"
