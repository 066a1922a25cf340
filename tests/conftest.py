import os

os.environ.setdefault("MUJOCO_GL", "egl")

import csac_arm  # noqa: E402,F401  (registers the envs)
