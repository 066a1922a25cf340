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
