"""csac_arm: energy-aware constrained SAC for articulated-object manipulation."""

import os

# Headless MuJoCo rendering by default (EGL); a user's own choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")

from .envs import ENV_IDS, make_env, register_envs  # noqa: E402

register_envs()

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "make_env", "register_envs"]
