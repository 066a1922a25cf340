"""The piecewise-constant budget schedule theta(step) (paper Section 5.4)."""

from __future__ import annotations

import bisect


class BudgetSchedule:
    """theta(step) = the theta of the last (start, theta) pair with start <= step.

    With ``fractions=True`` the starts are fractions of ``total_steps`` (so the paper's
    0 / 3e5 / 6e5 / 1e6 of a ~1.2e6-step run can be replayed on a shorter run)."""

    def __init__(self, points, fractions: bool = False, total_steps: int | None = None):
        pts = sorted((float(s), float(t)) for s, t in points)
        if not pts or pts[0][0] != 0:
            raise ValueError(f"the budget schedule must start at 0, got {points}")
        if any(t < 0 for _, t in pts):
            raise ValueError(f"budgets must be non-negative, got {points}")
        if fractions:
            if total_steps is None or total_steps <= 0:
                raise ValueError("a schedule in fractions of the run needs total_steps")
            if any(s > 1 for s, _ in pts):
                raise ValueError(f"fractional schedule starts must lie in [0, 1], got {points}")
            pts = [(s * total_steps, t) for s, t in pts]
        self.starts, self.values = [s for s, _ in pts], [t for _, t in pts]

    def __call__(self, step: int) -> float:
        return self.values[bisect.bisect_right(self.starts, step) - 1]

