#!/usr/bin/env bash
# Set up a fresh machine for csac_arm (idempotent; a second run only checks):
#   1. Debian's EGL/Mesa packages for headless MuJoCo rendering (MUJOCO_GL=egl), if missing;
#   2. a virtual environment in .venv (override with VENV=...);
#   3. PyTorch's CPU wheel, pinned, BEFORE the package: an open-ended 'torch' requirement
#      installed first would pull a CUDA build of several GB;
#   4. the package itself, editable, with its test extras (pytest, the ruff linter).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV=${VENV:-.venv}
PY=${PYTHON:-python3}
TORCH=${TORCH_VERSION:-2.13.0}

missing=()
for pkg in libegl1 libgl1-mesa-dri libegl-mesa0; do
  dpkg -s "$pkg" >/dev/null 2>&1 || missing+=("$pkg")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "setup: installing Debian packages: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${missing[@]}" >/dev/null
fi

"$PY" -c 'import sys; assert sys.version_info >= (3, 11), "csac_arm needs Python >= 3.11"'
[ -x "$VENV/bin/python" ] || "$PY" -m venv "$VENV"
pip() { "$VENV/bin/python" -m pip --disable-pip-version-check -q "$@"; }
if ! "$VENV/bin/python" -c "import torch, sys; sys.exit(torch.__version__.split('+')[0] != '$TORCH')" 2>/dev/null; then
  echo "setup: installing torch==$TORCH (CPU wheel)"
  pip install "torch==$TORCH"
fi
if ! "$VENV/bin/python" -c "import csac_arm, pytest, ray.tune, onnxruntime, onnxscript" 2>/dev/null \
    || [ ! -x "$VENV/bin/ruff" ]; then
  echo "setup: installing csac_arm and its dependencies"
  pip install -e ".[test]"
fi
echo "setup: ready ($VENV, $("$VENV/bin/python" -c 'import mujoco, torch; print("mujoco", mujoco.__version__, "torch", torch.__version__)'))"
