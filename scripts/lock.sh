#!/usr/bin/env bash
# Re-lock: a clean set-up of the newest releases within pyproject.toml's ranges, the default test
# run on it, and, only if that passes, its exact versions written to requirements.lock.
#   bash scripts/lock.sh            # in a throw-away venv under runs/lock-venv
# Commit requirements.lock with the test figures it passed with.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=runs/lock-venv
rm -rf "$VENV"
RADAR_VENV="$VENV" RADAR_LATEST=1 bash scripts/setup.sh
"$VENV/bin/python" -m pytest -q
{
  echo "# The exact versions the default test run passed with (bash scripts/lock.sh, $(date -u +%Y-%m-%d),"
  echo "# $("$VENV/bin/python" --version), $(uname -m)). scripts/setup.sh installs them; pyproject.toml keeps the ranges."
  echo "# torch is locked without its local label: the CPU build (+cpu) and the CUDA build both meet it."
  "$VENV/bin/python" -m pip freeze --exclude-editable --disable-pip-version-check | sed -E 's/^(torch==[^+]*)\+.*/\1/'
} > requirements.lock
"$VENV/bin/python" scripts/check_lock.py requirements.lock
echo "lock: wrote requirements.lock ($(grep -c '==' requirements.lock) packages)"
