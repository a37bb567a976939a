#!/usr/bin/env bash
# The test suite, from nothing: venv, install, MENAGERIE_ROOT, pytest. Extra arguments go to pytest.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
exec .venv/bin/python -m pytest -q "$@"
