"""Episode statistics: one accumulator for every rollout (training episodes, evaluations,
oracle rollouts, demonstrations) and one summary of many episodes, so that every table,
CSV and JSON names a quantity the same way.

Names (per episode, sums over its steps):
  ret     return (sum of rewards)
  energy  sum of the step's mean ||qdot||^2 over the 7 arm joints (Eq. 35 without beta)
  work    mechanical work of the arm's actuators, sum |tau . qdot| dt, in joules
  cost    constraint cost, beta * energy (Eq. 35)
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

SUMMED = ("energy", "work", "cost")
"""The env's ``info`` entries that an episode sums (with the reward, as ``ret``)."""


@dataclass
class EpisodeStats:
    """One episode, accumulated step by step with ``add``."""

    ret: float = 0.0
    energy: float = 0.0
    work: float = 0.0
    cost: float = 0.0
    steps: int = 0
    success: bool = False
    steps_to_success: int | None = None
    """The step (1-based) of the first successful step; None if it never succeeded."""
    progress: float | None = None
    """The task progress after the last step."""
    physics_error: str | None = None
    """The env's physics error, if the episode ended on one."""
    object: str | None = None
    """The object instance's name (from the reset info)."""

    def add(self, reward: float, info: dict) -> None:
        self.ret += float(reward)
        self.energy += float(info.get("energy", 0.0))
        self.work += float(info.get("work", 0.0))
        self.cost += float(info.get("cost", 0.0))
        self.steps += 1
        if info.get("success") and not self.success:
            self.success, self.steps_to_success = True, self.steps
        self.progress = info.get("progress", self.progress)
        self.physics_error = info.get("physics_error", self.physics_error)

    @property
    def cost_per_step(self) -> float:
        return self.cost / max(self.steps, 1)

    def as_dict(self) -> dict:
        return asdict(self)


def summarise(episodes: list[EpisodeStats], horizon: int | None = None) -> dict:
    """Means over episodes (the paper's Section 5 metrics and ours): success_rate, ret,
    energy, work, cost; cost_per_step over all their steps; steps_to_success over the
    successful episodes (NaN if none); physics_errors counted. With the env's ``horizon``
    (max_steps) also cost_per_horizon_step: the mean episode cost over the whole horizon,
    the steps after success at zero cost (``AgentConfig.budget_unit`` 'horizon')."""
    if not episodes:
        raise ValueError("no episodes to summarise")
    mean = lambda k: float(np.mean([getattr(e, k) for e in episodes]))  # noqa: E731
    ok = [e.steps_to_success for e in episodes if e.success]
    extra = {} if horizon is None else dict(cost_per_horizon_step=mean("cost") / horizon)
    return dict(success_rate=mean("success"), ret=mean("ret"), energy=mean("energy"), work=mean("work"),
                cost=mean("cost"), **extra,
                cost_per_step=float(sum(e.cost for e in episodes) / max(sum(e.steps for e in episodes), 1)),
                steps_to_success=float(np.mean(ok)) if ok else float("nan"),
                physics_errors=int(sum(e.physics_error is not None for e in episodes)))
