#!/usr/bin/env bash
# Set-up on a fresh machine: MONA (if missing), a venv, nnltl.
#   scripts/setup.sh        what runs need: nnltl and its dependencies, no PyTorch
#   scripts/setup.sh dev    also PyTorch (CPU build) and the test tools: what `make test` needs
# Each step says what it does; pip shows its progress.
set -euo pipefail
cd "$(dirname "$0")/.."
MODE=${1:-run}
VENV=${VENV:-.venv}
PYTHON=${PYTHON:-python3}
TORCH_VERSION=${TORCH_VERSION:-2.13.0}
TORCH_CPU_INDEX=https://download.pytorch.org/whl/cpu
STEPS=3; [ "$MODE" = dev ] && STEPS=4
say() { echo "setup [$1/$STEPS]: $2"; }

if command -v mona >/dev/null 2>&1; then
  say 1 "MONA found at $(command -v mona)"
else
  say 1 "installing MONA (Debian package mona) with apt-get"
  SUDO=""; [ "$(id -u)" -ne 0 ] && command -v sudo >/dev/null 2>&1 && SUDO="sudo"
  if ! { $SUDO apt-get update && $SUDO apt-get install -y mona; }; then
    echo "setup: WARNING: could not install MONA; run with dfa=progression (pure Python), the MONA tests will fail" >&2
  fi
fi

if [ -x "$VENV/bin/python" ]; then
  say 2 "virtual environment $(cd "$VENV" && pwd) exists"
else
  say 2 "creating the virtual environment $VENV (in $(pwd))"
  "$PYTHON" -m venv "$VENV"
fi
VENV_DIR=$(cd "$VENV" && pwd)
PIP=("$VENV/bin/python" -m pip install --progress-bar on)

if [ "$MODE" = dev ]; then
  # PyTorch first, pinned to the CPU build: left to the resolver, plain PyPI gives a multi-GB CUDA build.
  # Where pip's own index already offers a CPU build (a local wheel, a mirror), that one is taken.
  if [ -n "${TORCH_INDEX_URL:-}" ]; then
    TORCH_ARGS=(--index-url "$TORCH_INDEX_URL")
  elif "$VENV/bin/python" -m pip install --dry-run --quiet --report - "torch==$TORCH_VERSION" 2>/dev/null | grep -q '"nvidia-'; then
    TORCH_ARGS=(--index-url "$TORCH_CPU_INDEX")
  else
    TORCH_ARGS=()
  fi
  FROM="from the index pip is configured with"; [ ${#TORCH_ARGS[@]} -gt 0 ] && FROM="from ${TORCH_ARGS[1]}"
  say 3 "installing PyTorch $TORCH_VERSION, CPU build, $FROM (only tests, training and torch controllers need it)"
  "${PIP[@]}" "${TORCH_ARGS[@]}" "torch==$TORCH_VERSION"
  say 4 "installing nnltl (editable, from $(pwd)) with the test tools: pip install -e '.[dev]'"
  "${PIP[@]}" -e ".[dev]"
  touch "$VENV/.setup-dev-stamp"
else
  say 3 "installing nnltl (editable, from $(pwd)) and its dependencies: pip install -e ."
  "${PIP[@]}" -e .
fi
touch "$VENV/.setup-stamp"
TORCH=$("$VENV/bin/python" -c 'import torch; print("torch", torch.__version__)' 2>/dev/null || echo "no torch (pip install 'nnltl[torch]' for torch controllers and training)")
MONA=$(mona -v 2>/dev/null | head -n1 || true)
echo "setup: done in $VENV_DIR: nnltl $("$VENV/bin/python" -c 'from importlib.metadata import version; print(version("nnltl"))'), $TORCH, ${MONA:-no MONA}"
echo "setup: activate it with: . $VENV_DIR/bin/activate"
