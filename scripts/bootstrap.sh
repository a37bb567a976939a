#!/usr/bin/env bash
# Creates .venv (Python 3.12) and installs the project with its test extras, once.
# Sourced by main.sh and test.sh; re-installs only when pyproject.toml changed.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python_bin="${PYTHON:-}"
if [ -z "$python_bin" ]; then
  if command -v pyenv >/dev/null 2>&1 && pyenv prefix 3.12 >/dev/null 2>&1; then
    python_bin="$(pyenv prefix 3.12)/bin/python3"
  else
    python_bin="$(command -v python3.12 || command -v python3)"
  fi
fi
"$python_bin" -c 'import sys; sys.exit(0 if sys.version_info >= (3, 12) else 1)' || {
  echo "Python >= 3.12 is needed (lerobot 0.6 requires it); set PYTHON=/path/to/python3.12" >&2; exit 1; }
if [ ! -x .venv/bin/python ]; then
  "$python_bin" -m venv .venv
fi
stamp=.venv/.installed-$(cat pyproject.toml constraints.txt | sha1sum | cut -c1-12)
if [ ! -f "$stamp" ]; then
  .venv/bin/python -m pip install --quiet --upgrade pip
  # constraints.txt pins every package to the version the tests passed with (scripts/refresh_constraints.sh)
  .venv/bin/python -m pip install --quiet -e ".[dev]" -c constraints.txt
  rm -f .venv/.installed-* && touch "$stamp"
fi
# Offline machines read the robot models from a local MuJoCo Menagerie copy.
if [ -z "${MENAGERIE_ROOT:-}" ] && [ -d "$root/../shared/menagerie" ]; then
  export MENAGERIE_ROOT="$root/../shared/menagerie"
fi
