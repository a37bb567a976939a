#!/usr/bin/env bash
# The test suite, from nothing: venv, install, MENAGERIE_ROOT, pytest. Extra arguments go to pytest.
# The test files are shared out over TEST_WORKERS processes (pytest-xdist, default 2: most tests run
# one physics thread); TEST_WORKERS=0 runs them in this process.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
workers="${TEST_WORKERS:-2}"
if [ "$workers" = 0 ]; then
  exec .venv/bin/python -m pytest -q "$@"
fi
exec .venv/bin/python -m pytest -q -n "$workers" --dist loadfile --durations=15 "$@"
