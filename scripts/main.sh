#!/usr/bin/env bash
# The main job on built-in defaults: demos -> LeRobot dataset -> policy -> rollout report.
# Extra arguments go to pipeline.py (see its --help).
set -euo pipefail
source "$(dirname "${BASH_SOURCE[0]}")/bootstrap.sh"
exec .venv/bin/python pipeline.py "$@"
