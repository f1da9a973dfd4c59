#!/usr/bin/env bash
# Idempotent set-up for a fresh Debian machine (bookworm or newer), CPU or GPU.
#   - Debian packages: libllvm19 (Dr.Jit's LLVM backend aborts on mesh scenes with LLVM 15)
#   - a virtual environment in .venv (override with RADAR_VENV)
#   - PyTorch: CPU build 2.13.0 unless a CUDA GPU is present (then the default CUDA wheel)
#   - this project, editable, with its test extras
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="${RADAR_VENV:-.venv}"
PY="${PYTHON:-python3}"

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
    echo "setup: GPU found, installing PyTorch with CUDA"
    "${PIP[@]}" "torch>=2.4"
  else
    # Pinned: an unpinned torch pulls a multi-GB CUDA build even on CPU-only machines.
    echo "setup: installing PyTorch 2.13.0 (CPU)"
    "${PIP[@]}" "torch==2.13.0" || "${PIP[@]}" "torch==2.13.0" --index-url https://download.pytorch.org/whl/cpu
  fi
fi

# Editable install; a marker file skips the resolver when pyproject.toml has not changed.
stamp="$VENV/.radar-installed"
if [ ! -f "$stamp" ] || [ pyproject.toml -nt "$stamp" ]; then
  echo "setup: installing radarsim + radarhd and their dependencies"
  "${PIP[@]}" -e ".[test]"
  touch "$stamp"
fi
echo "setup: ready ($VENV)"
