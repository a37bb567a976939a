#!/usr/bin/env bash
# The main job on built-in defaults. Extra arguments go to the showcase CLI.
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
exec .venv/bin/python -m vihateleop_envs.showcase "$@"
