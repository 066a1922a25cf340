"""A run's progress log: one row per training episode and per evaluation, kept in memory
(and in the checkpoint, for exact resume), written to ``progress.csv`` atomically and to
TensorBoard (``tb/``) as it comes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..common.io import atomic_write_csv

FIRST_COLUMNS = ("kind", "step", "episode", "wall_s")


class RunLog:
    def __init__(self, out: Path, rows: list[dict] | None = None):
        self.out, self.rows, self._tb = Path(out), list(rows or []), None

    def open(self, step: int) -> None:
        """Start the TensorBoard writer; events after ``step`` (a resumed run's) are dropped."""
        from torch.utils.tensorboard import SummaryWriter

        self._tb = SummaryWriter(self.out / "tb", purge_step=step)

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()
            self._tb = None

    def add(self, row: dict, prefix: str) -> None:
        """Append ``row`` (with 'kind', 'step', ...) and send its finite numbers to TensorBoard
        under ``prefix/``."""
        self.rows.append(row)
        if self._tb is None:
            return
        for k, v in row.items():
            if k not in ("kind", "step", "episode") and isinstance(v, (int, float)) and np.isfinite(v):
                self._tb.add_scalar(f"{prefix}/{k.removeprefix(prefix + '_')}", v, row["step"])

    def last(self, kind: str) -> dict | None:
        return next((r for r in reversed(self.rows) if r["kind"] == kind), None)

    def write_csv(self) -> None:
        keys = sorted({k for r in self.rows for k in r}, key=lambda k: (k not in FIRST_COLUMNS, k))
        atomic_write_csv(self.out / "progress.csv", self.rows, keys)
