#!/usr/bin/env bash
# Create (or reuse) a standalone venv with robosuite for benchmarks/robosuite_door.py.
#
# Usage: bash benchmarks/robosuite_venv.sh [VENV_DIR]   (default: benchmarks/.robosuite-venv)
#
# robosuite gets its own venv, separate from the project's .venv, because its
# dependency mink==0.0.5 pins numpy<2 and robosuite 1.5.2 is incompatible with
# mujoco >= 3.10 (mj_fullM signature / MjData.qM changes in 3.10-3.11, joint-type
# enum assertion failure in >= 3.12, including 4.x). Tested here (Python 3.11):
#   mujoco 3.3.7, 3.4.0, 3.8.1, 3.9.0 -> Door/Panda works; 3.10.0, 3.11.0, 3.12.0,
#   3.17.0, 4.0.1 -> robosuite fails at env creation. We pin the newest working one.
# Torch is deliberately not installed (Door needs none); a constraint makes pip fail
# loudly if anything tries to pull it in.
# Rendering is headless through EGL (MUJOCO_GL=egl, PYOPENGL_PLATFORM=egl), which needs
# the Debian packages libegl1 libgl1-mesa-dri libegl-mesa0 (installed only if missing).
set -euo pipefail

ROBOSUITE_VERSION=1.5.2
MUJOCO_VERSION=3.9.0

HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
VENV_DIR="${1:-$HERE/.robosuite-venv}"
PYTHON="${PYTHON:-python3}"

# --- Debian packages for headless EGL rendering (only if missing) -------------------
missing=()
for pkg in libegl1 libgl1-mesa-dri libegl-mesa0; do
    if ! dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q 'install ok installed'; then
        missing+=("$pkg")
    fi
done
if ((${#missing[@]})); then
    echo "[robosuite_venv] installing Debian packages: ${missing[*]}" >&2
    SUDO=""
    if [ "$(id -u)" -ne 0 ]; then SUDO="sudo"; fi
    $SUDO apt-get update
    DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y --no-install-recommends "${missing[@]}"
fi

# --- Reuse the venv if it already has the pinned versions ----------------------------
check_venv() {
    [ -x "$VENV_DIR/bin/python" ] || return 1
    MUJOCO_GL=egl PYOPENGL_PLATFORM=egl "$VENV_DIR/bin/python" - "$ROBOSUITE_VERSION" "$MUJOCO_VERSION" <<'EOF' 2>/dev/null
import sys
import mujoco
import robosuite
ok = robosuite.__version__ == sys.argv[1] and mujoco.__version__ == sys.argv[2]
sys.exit(0 if ok else 1)
EOF
}

if check_venv; then
    echo "[robosuite_venv] reusing $VENV_DIR (robosuite $ROBOSUITE_VERSION, mujoco $MUJOCO_VERSION)" >&2
    exit 0
fi

echo "[robosuite_venv] creating $VENV_DIR" >&2
[ -x "$VENV_DIR/bin/python" ] || "$PYTHON" -m venv "$VENV_DIR"

# Exact pins for the whole dependency closure (resolved on Python 3.11, 2 cores, no GPU),
# so the benchmark environment is reproducible. "torch<0" can never be satisfied:
# if any package required torch, pip would stop with a resolution error instead of
# downloading a multi-GB CUDA build.
CONSTRAINTS="$(mktemp)"
trap 'rm -f "$CONSTRAINTS"' EXIT
cat >"$CONSTRAINTS" <<EOF
robosuite==$ROBOSUITE_VERSION
mujoco==$MUJOCO_VERSION
torch<0
absl-py==2.5.1
etils==1.15.0
evdev==2.0.0
fsspec==2026.9.0
glfw==2.11.1
iniconfig==2.3.1
llvmlite==0.50.0
mink==0.0.5
numba==0.68.1
numpy==1.26.4
opencv-python==4.11.0.86
packaging==26.4
pillow==13.0.0
pluggy==1.7.0
Pygments==2.21.0
pynput==1.8.2
PyOpenGL==3.1.10
pytest==9.2.0
python-xlib==0.33
qpsolvers==4.13.0
quadprog==0.1.14
scipy==1.17.1
six==1.17.0
termcolor==3.4.0
tqdm==4.70.1
typing_extensions==4.16.0
websockets==17.4
zipp==4.1.2
EOF

"$VENV_DIR/bin/python" -m pip install --upgrade --constraint "$CONSTRAINTS" \
    "robosuite==$ROBOSUITE_VERSION" "mujoco==$MUJOCO_VERSION"

if "$VENV_DIR/bin/python" -m pip show torch >/dev/null 2>&1; then
    echo "[robosuite_venv] ERROR: torch ended up in $VENV_DIR; it must not" >&2
    exit 1
fi
if ! check_venv; then
    echo "[robosuite_venv] ERROR: $VENV_DIR does not import robosuite $ROBOSUITE_VERSION / mujoco $MUJOCO_VERSION" >&2
    exit 1
fi
echo "[robosuite_venv] ready: $VENV_DIR (robosuite $ROBOSUITE_VERSION, mujoco $MUJOCO_VERSION)" >&2
