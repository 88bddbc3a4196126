#!/usr/bin/env bash
# Runs the viewer's tests (see run_tests.py) with the Python of $PYTHON, or
# of the venv given as $1 (e.g. target/viewer-venv), or python3.
#   viewer/tests/run_tests.sh [VENV] [run_tests.py options]
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
if [[ $# -gt 0 && -x "$1/bin/python" ]]; then
  PYTHON="$1/bin/python"
  shift
fi
exec "${PYTHON:-python3}" "$here/run_tests.py" "$@"
