#!/usr/bin/env bash
# The foreign object set's third-party files, from the suites' own wheels on PyPI (not
# installed, not vendored here): robosuite 1.5.2 (MIT licence) -> assets/robosuite/, and
# MuJoCo Playground 0.2.0 (package `playground`, Apache 2.0) -> assets/playground/.
# Usage: bash examples/foreign/fetch.sh   (needs the package registry, once)
set -euo pipefail
here="$(cd "$(dirname "$0")" && pwd)"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
python -m pip download --no-deps -q robosuite==1.5.2 -d "$tmp"
mkdir -p "$here/assets/robosuite"
python - "$tmp"/robosuite-1.5.2-*.whl "$here/assets/robosuite" <<'PY'
import sys, zipfile
wheel, out = sys.argv[1], sys.argv[2]
keep = ("objects/door.xml", "textures/light-wood.png", "textures/dark-wood.png", "textures/brass-ambra.png")
with zipfile.ZipFile(wheel) as z:
    for name in z.namelist():
        for k in keep:
            if name == f"robosuite/models/assets/{k}":
                target = f"{out}/{k}"
                import os
                os.makedirs(os.path.dirname(target), exist_ok=True)
                open(target, "wb").write(z.read(name))
print("wrote", out)
PY
python -m pip download --no-deps -q playground==0.2.0 -d "$tmp"
mkdir -p "$here/assets/playground"
python - "$tmp"/playground-0.2.0-*.whl "$here/assets/playground" <<'PY'
import sys, zipfile
wheel, out = sys.argv[1], sys.argv[2]
name = "mujoco_playground/_src/manipulation/franka_emika_panda/xmls/mjx_cabinet.xml"
with zipfile.ZipFile(wheel) as z:
    open(f"{out}/mjx_cabinet.xml", "wb").write(z.read(name))
print("wrote", out)
PY
