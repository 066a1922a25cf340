"""Held-out-validation success of the fine-tuning pilot's variants, mean over seeds:
`python results/pilots/finetune-r2/plot.py` writes curves.png and curves.csv beside it."""

import csv
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

here = Path(__file__).resolve().parent
rows, fig = [], plt.figure(figsize=(5.5, 3.6))
for variant, label in (("A", "A: cpu.json protocol (episodes cost)"),
                       ("D", "D: + deterministic cost, actor held 1000 steps")):
    curves = []
    for seed_dir in sorted((here / variant).glob("seed*")):
        ev = [r for r in csv.DictReader((seed_dir / "progress.csv").open()) if r["kind"] == "eval"]
        curves.append([float(r["eval_success_rate"]) for r in ev])
        steps = [int(r["step"]) for r in ev]
    mean = np.mean(curves, axis=0)
    plt.plot(steps, mean, marker="o", label=label)
    rows += [dict(variant=variant, step=s, success_mean=m, seeds=len(curves)) for s, m in zip(steps, mean)]
plt.axhline(rows[0]["success_mean"] - 0.10, color="gray", ls=":", label="warm start - 10 points")
plt.xlabel("env steps")
plt.ylabel("validation success (20 fixed episodes)")
plt.title("OpenDoor, demo-seeded CSAC, 2 seeds")
plt.legend(fontsize=7)
plt.savefig(here / "curves.png", dpi=110, bbox_inches="tight")
with (here / "curves.csv").open("w", newline="") as f:
    w = csv.DictWriter(f, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
