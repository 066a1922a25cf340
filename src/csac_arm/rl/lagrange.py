"""Lagrange multipliers for the energy constraint J_c <= theta (paper Eqs. 19 and 26).

``Lagrange``: projected dual ascent, lambda <- max(0, lambda + eta (J_c_hat - theta)).
``PIDLagrange``: Stooke, Achiam and Abbeel (2020), lambda = max(0, Kp e + Ki I + Kd de)
with e = J_c_hat - theta, the integral I kept non-negative, and the derivative taken on
the (smoothed) cost; it damps the oscillation of plain dual ascent.
Both are small standalone classes with a state dict, usable by any algorithm.
"""

from __future__ import annotations

import math


class Lagrange:
    """Plain dual ascent (Eq. 26)."""

    def __init__(self, init: float = 1.0, lr: float = 1e-3, max_value: float = math.inf):
        if init < 0 or lr <= 0:
            raise ValueError(f"Lagrange needs init >= 0 and lr > 0, got init={init}, lr={lr}")
        self.value, self.lr, self.max_value = float(init), float(lr), float(max_value)

    def update(self, cost_estimate: float, budget: float) -> float:
        """One dual step with the constraint estimate J_c_hat against the budget theta."""
        if not math.isfinite(cost_estimate):
            raise ValueError(f"the cost estimate for the Lagrange update is {cost_estimate}")
        self.value = min(max(0.0, self.value + self.lr * (cost_estimate - budget)), self.max_value)
        return self.value

    def state_dict(self) -> dict:
        return dict(value=self.value, lr=self.lr, max_value=self.max_value)

    def load_state_dict(self, state: dict) -> None:
        self.value, self.lr, self.max_value = state["value"], state["lr"], state["max_value"]


class PIDLagrange:
    """PID Lagrangian: proportional, integral and derivative terms on the violation."""

    def __init__(self, kp: float = 0.05, ki: float = 1e-3, kd: float = 0.01, init: float = 1.0,
                 ema: float = 0.9, max_value: float = math.inf):
        if min(kp, ki, kd) < 0 or not 0 <= ema < 1:
            raise ValueError(f"PIDLagrange needs kp, ki, kd >= 0 and 0 <= ema < 1, got {kp}, {ki}, {kd}, {ema}")
        self.kp, self.ki, self.kd, self.ema, self.max_value = kp, ki, kd, ema, max_value
        # The integral starts so that the first output equals ``init`` (lambda_0).
        self.integral = init / ki if ki > 0 else 0.0
        self.smoothed: float | None = None
        self.previous: float | None = None
        self.value = float(init)

    def update(self, cost_estimate: float, budget: float) -> float:
        if not math.isfinite(cost_estimate):
            raise ValueError(f"the cost estimate for the Lagrange update is {cost_estimate}")
        error = cost_estimate - budget
        self.integral = max(0.0, self.integral + error)
        if self.ki > 0 and math.isfinite(self.max_value):  # no wind-up while lambda sits at its cap
            self.integral = min(self.integral, self.max_value / self.ki)
        self.smoothed = cost_estimate if self.smoothed is None else self.ema * self.smoothed + (1 - self.ema) * cost_estimate
        deriv = 0.0 if self.previous is None else max(0.0, self.smoothed - self.previous)
        self.previous = self.smoothed
        self.value = min(max(0.0, self.kp * error + self.ki * self.integral + self.kd * deriv), self.max_value)
        return self.value

    def state_dict(self) -> dict:
        return dict(kp=self.kp, ki=self.ki, kd=self.kd, ema=self.ema, max_value=self.max_value,
                    integral=self.integral, smoothed=self.smoothed, previous=self.previous, value=self.value)

    def load_state_dict(self, state: dict) -> None:
        for k, v in state.items():
            setattr(self, k, v)
