"""A one-step CMDP whose constrained optimum is known in closed form, to validate the
Lagrangian machinery.

Observation: a constant 1. Action a in [-1, 1]. The episode ends after one step with
reward r = a and cost c = a^2. Unconstrained, the best policy plays a = 1 (cost 1).
Under E[c] <= theta < 1 the best policy plays a = sqrt(theta) (deterministically; any
spread sigma^2 lowers the return to sqrt(theta - sigma^2)): return sqrt(theta).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces


class TradeoffCMDP(gym.Env):
    def __init__(self):
        self.observation_space = spaces.Box(0.0, 2.0, shape=(1,), dtype=np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32)

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        return np.ones(1, np.float32), {}

    def step(self, action):
        a = float(np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[0], -1, 1))
        return np.ones(1, np.float32), a, True, False, {"cost": a * a}

    @staticmethod
    def optimum(theta: float) -> float:
        """The constrained optimal return."""
        return float(np.sqrt(min(theta, 1.0)))


class PointPendulum(gym.Wrapper):
    """Pendulum-v1 seen as a point cloud, to check that an end-to-end PointNet learns: the
    rod is ``n_points`` points from the pivot to the tip (xyz, z = 0, in metres of a 1 m rod,
    with ``jitter`` Gaussian noise, in random order, one part class), and the flat observation
    holds only the angular velocity. The angle, which the task needs, is in the points alone.
    Reward as Pendulum-v1's; cost 0 (the algorithms' mechanics, not the constraint)."""

    def __init__(self, n_points: int = 32, jitter: float = 0.01):
        super().__init__(gym.make("Pendulum-v1"))
        self.n_points, self.jitter = n_points, jitter
        self.observation_space = spaces.Dict(
            points=spaces.Box(-2.0, 2.0, shape=(n_points, 4), dtype=np.float32),
            part_present=spaces.Box(0.0, 1.0, shape=(1,), dtype=np.float32),
            velocity=spaces.Box(-1.0, 1.0, shape=(1,), dtype=np.float32))
        self._rng = np.random.default_rng()

    def _observe(self, obs: np.ndarray) -> dict:
        cos, sin, thdot = (float(v) for v in obs)
        r = self._rng.uniform(0.0, 1.0, self.n_points)
        xyz = np.stack([r * sin, r * cos, np.zeros_like(r)], axis=1)
        xyz += self._rng.normal(0.0, self.jitter, xyz.shape)
        pts = np.concatenate([xyz, np.ones((self.n_points, 1))], axis=1).astype(np.float32)
        return dict(points=pts, part_present=np.ones(1, np.float32), velocity=np.array([thdot / 8.0], np.float32))

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        return self._observe(obs), info

    def step(self, action):
        obs, reward, term, trunc, info = self.env.step(action)
        return self._observe(obs), reward, term, trunc, {**info, "cost": 0.0}


gym.register("PointPendulum-v1", entry_point=PointPendulum)  # Pendulum-v1 inside keeps its 200-step limit
