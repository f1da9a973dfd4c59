#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian machine (bookworm or newer), CPU or GPU.
#   - Debian packages: libllvm19 (Dr.Jit's LLVM backend aborts on mesh scenes with LLVM 15)
#   - a virtual environment in .venv (override with RADAR_VENV)
#   - PyTorch at the lock's version: the CPU build unless a CUDA GPU is present (then the CUDA build)
#   - this project, editable, with its test extras, every package at requirements.lock's version
#     (a lock of the versions the test suite passed with; pyproject.toml keeps the ranges)
#   - then scripts/check_lock.py: which installed package differs from the lock (none, or it fails)
# RADAR_LATEST=1 installs the newest releases within pyproject.toml's ranges instead (torch kept
# as installed) and lists where they differ from the lock; a later plain run returns to the lock.
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${RADAR_VENV:-.venv}"
PY="${PYTHON:-python3}"
LOCK=requirements.lock
LATEST="${RADAR_LATEST:-0}"
TORCH_PIN="$(grep -E '^torch==' "$LOCK")"

need_apt=()
dpkg -s libllvm19 >/dev/null 2>&1 || need_apt+=(libllvm19)
"$PY" -c "import venv, ensurepip" >/dev/null 2>&1 || need_apt+=(python3-venv)
if [ ${#need_apt[@]} -gt 0 ]; then
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  echo "setup: installing Debian packages: ${need_apt[*]}"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_apt[@]}" >/dev/null
fi

if [ ! -x "$VENV/bin/python" ]; then
  echo "setup: creating virtual environment $VENV"
  "$PY" -m venv "$VENV"
fi
PIP=("$VENV/bin/python" -m pip install --disable-pip-version-check -q)

if ! "$VENV/bin/python" -c "import torch" >/dev/null 2>&1; then
  if command -v nvidia-smi >/dev/null 2>&1 && nvidia-smi -L >/dev/null 2>&1; then
    echo "setup: GPU found, installing PyTorch ($TORCH_PIN) with CUDA"
    "${PIP[@]}" "$TORCH_PIN"
  else
    # Pinned (the lock's): an unpinned torch pulls the newest multi-GB CUDA build on CPU-only machines.
    echo "setup: installing PyTorch ($TORCH_PIN, CPU)"
    "${PIP[@]}" "$TORCH_PIN" || "${PIP[@]}" "$TORCH_PIN" --index-url https://download.pytorch.org/whl/cpu
  fi
fi

stamp="$VENV/.radar-installed"
if [ "$LATEST" != "0" ]; then
  echo "setup: RADAR_LATEST=$LATEST: the newest releases within pyproject.toml's ranges, not $LOCK"
  keep_torch="$(mktemp)"
  "$VENV/bin/python" -c "from importlib.metadata import version; print('torch==' + version('torch'))" > "$keep_torch"
  "${PIP[@]}" --upgrade --upgrade-strategy eager -c "$keep_torch" -e ".[test]"
  rm -f "$keep_torch" "$stamp"  # a later plain set-up reinstalls the lock
  "$VENV/bin/python" scripts/check_lock.py "$LOCK" || true
  echo "setup: ready ($VENV, newest releases)"
  exit 0
fi

# Editable install at the lock's versions; skipped when the stamp is newer than pyproject.toml and
# the lock and every locked package is installed at its version.
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ] || [ "$LOCK" -nt "$stamp" ] \
    || ! "$VENV/bin/python" scripts/check_lock.py "$LOCK" --quiet >/dev/null; then
  echo "setup: installing radarsim + radarhd and their dependencies at $LOCK's versions"
  "${PIP[@]}" -c "$LOCK" -e ".[test]"
  touch "$stamp"
fi
"$VENV/bin/python" scripts/check_lock.py "$LOCK"
echo "setup: ready ($VENV)"
