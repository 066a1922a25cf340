"""csac_arm: energy-aware constrained SAC for articulated-object manipulation."""

import os

# Headless MuJoCo rendering by default (EGL); a user's own choice wins.
os.environ.setdefault("MUJOCO_GL", "egl")
# One OpenBLAS thread: the perception's NumPy products are small, and OpenBLAS threads
# spinning after them stall PyTorch's threads (perception latency 46 -> 29 ms per frame,
# BENCHMARKS.md). Effective when csac_arm is imported before NumPy; a user's choice wins.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from .envs import ENV_IDS, make_env, register_envs  # noqa: E402

register_envs()

__version__ = "0.1.0"
__all__ = ["ENV_IDS", "make_env", "register_envs"]
