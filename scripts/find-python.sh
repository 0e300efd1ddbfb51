#!/usr/bin/env bash
# Print a Python >= 3.11 interpreter to build the virtual environment with, or explain.
set -euo pipefail
for candidate in "${PYTHON:-}" python3.11 python3.12 python3.13 python3; do
  [ -n "$candidate" ] || continue
  if command -v "$candidate" >/dev/null 2>&1 &&
     "$candidate" -c 'import sys, venv; sys.exit(sys.version_info < (3, 11))' 2>/dev/null; then
    command -v "$candidate"; exit 0
  fi
done
echo "ErrP Lab needs Python 3.11 or newer with venv (Debian: apt-get install python3 python3-venv)." >&2
exit 1
