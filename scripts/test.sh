#!/usr/bin/env bash
# Run the test suite (pytest over test/, extra args passed on).
set -euo pipefail
source "$(dirname "$0")/env.sh"
cd "$root"
exec "$venv/bin/python" -m pytest test/ "$@"
