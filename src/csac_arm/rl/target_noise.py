"""A state observation whose target point is off by what a camera's estimate is off by
(``TrainConfig.target_noise``): a teacher that tolerates the error of the camera route.

Issue 12's camera drawer is the state drawer acting on the camera's task-state estimate,
and that teacher loses 10 / 25 points of success to a constant 10 / 20 mm bias on its target
(results/distill/README.md); the composite's estimate errors are mostly such a bias per
episode (near the handle ~20 mm, about twice that 30 cm away: ``scripts/estimate_errors.py
--analyse-trace``). So the noise is a bias drawn per episode, grown with the distance.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

FAR_M = 0.3
"""At this tool-to-target distance the bias is twice its size at the handle."""


def noisy_task(task: np.ndarray, tcp: np.ndarray, bias: np.ndarray) -> np.ndarray:
    """``task`` (``task_state``'s layout: target point at 0:3 and, from version 2, the
    target relative to the tool at 16:19) with its target moved by ``bias`` * (1 + d / FAR_M),
    d the true tool-to-target distance; the relative vector follows the moved target."""
    out = np.array(task, dtype=np.float32)
    d = float(np.linalg.norm(task[0:3] - tcp))
    out[0:3] = task[0:3] + bias * (1.0 + d / FAR_M)
    if len(task) >= 19:
        out[16:19] = out[0:3] - tcp
    return out


class TargetNoise(gym.ObservationWrapper):
    """A state env whose 'task' target point carries a per-episode Gaussian bias of
    per-coordinate std ``std`` (m) at the handle, ``noisy_task``'s growth with distance."""

    def __init__(self, env, std: float, seed: int):
        super().__init__(env)
        if std < 0:
            raise ValueError(f"target noise std must be >= 0 m, got {std}")
        if "task" not in getattr(env.observation_space, "spaces", {}):
            raise ValueError("target noise perturbs a state observation's 'task' entry; this env has none")
        self.std = std
        self.reseed(seed)
        self.bias = np.zeros(3)

    def reseed(self, seed: int) -> None:
        """Restart the stream of biases (a periodic evaluation draws the same ones every time)."""
        self.rng = np.random.default_rng(seed)

    def reset(self, **kw):
        self.bias = self.rng.normal(0.0, self.std, 3)
        return super().reset(**kw)

    def observation(self, obs):
        return dict(obs, task=noisy_task(obs["task"], np.asarray(obs["tcp_pose"][:3], np.float64), self.bias))
