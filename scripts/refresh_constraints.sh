#!/usr/bin/env bash
# Re-resolves the dependencies of pyproject.toml in a fresh virtual environment and writes the
# versions it got to constraints.txt. Run the tests afterwards (bash scripts/test.sh) before committing.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
cd "$root"
python_bin="${PYTHON:-$(pyenv prefix 3.12 2>/dev/null)/bin/python3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
"$python_bin" -m venv "$tmp/venv"
"$tmp/venv/bin/python" -m pip install --quiet --upgrade pip
"$tmp/venv/bin/python" -m pip install --quiet -e ".[dev]"
{
  echo "# Exact versions the test suite passed with (CI installs with -c constraints.txt)."
  echo "# Refresh: bash scripts/refresh_constraints.sh (a fresh venv from pyproject.toml, then pip freeze)."
  "$tmp/venv/bin/python" -m pip freeze --exclude-editable | grep -v "vihateleop"
} > constraints.txt
echo "wrote constraints.txt ($(grep -vc '^#' constraints.txt) packages); now run bash scripts/test.sh"
