"""Side-by-side traces of CSAC runs' multipliers: does lambda settle, does the deployed cost meet theta?

For each run's progress.csv: at every periodic evaluation, its success and energy, the deployed
(deterministic) policy's horizon cost, and the theta and lambda of the last training row before it.
Prints a markdown table (one row per run and evaluation step, every --every-th step) and, with
--png, plots the three traces. Issue 10.

    python scripts/multiplier_traces.py LABEL=RUN/progress.csv [LABEL=...] --every 20000 --png out.png
"""

from __future__ import annotations

import argparse
import csv
from pathlib import Path

from csac_arm.experiments.report import _f  # a CSV cell as a float, nan when empty (the report's reading)


def evaluations(path: Path) -> list[dict]:
    """One dict per periodic evaluation: step, success, energy, cost, theta, lam."""
    out, last = [], {}
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            if r["kind"] == "train":
                last = r
            elif r["kind"] == "eval":
                out.append(dict(step=int(float(r["step"])), success=_f(r["eval_success_rate"]),
                                energy=_f(r["eval_energy"]), cost=_f(r["eval_cost_per_horizon_step"]),
                                theta=_f(last.get("theta")), lam=_f(last.get("lam"))))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", help="LABEL=path/to/progress.csv")
    ap.add_argument("--every", type=int, default=10_000, help="table rows at multiples of this step")
    ap.add_argument("--png", type=Path, help="write the traces here")
    args = ap.parse_args()
    runs = {}
    for spec in args.runs:
        label, sep, path = spec.partition("=")
        if not sep or not Path(path).is_file():
            raise SystemExit(f"expected LABEL=path/to/progress.csv with an existing file, got {spec!r}")
        runs[label] = evaluations(Path(path))

    print("| run | step | success | energy | deployed cost | theta | lambda |")
    print("|---|---|---|---|---|---|---|")
    for label, evs in runs.items():
        for e in evs:
            if e["step"] > 0 and (round(e["step"] / 1000) * 1000) % args.every == 0:  # evals land a few steps late
                print(f"| {label} | {round(e['step'] / 1000)}k | {e['success']:.0%} | {e['energy']:.1f} "
                      f"| {e['cost']:.4f} | {e['theta']:.5f} | {e['lam']:.1f} |")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(1, 3, figsize=(13, 3.4))
        for label, evs in runs.items():
            steps = [e["step"] / 1000 for e in evs]
            line, = axes[0].plot(steps, [e["lam"] for e in evs], label=label)
            axes[1].plot(steps, [e["cost"] for e in evs], color=line.get_color(), label=label)
            axes[1].step(steps, [e["theta"] for e in evs], "--", where="post", color=line.get_color(), alpha=0.6)
            axes[2].plot(steps, [e["success"] for e in evs], color=line.get_color(), label=label)
        for ax, title in zip(axes, ("lambda", "deployed horizon cost (theta dashed)", "validation success")):
            ax.set_title(title)
            ax.set_xlabel("env steps (k)")
        axes[0].legend(fontsize=8)
        fig.tight_layout()
        args.png.parent.mkdir(parents=True, exist_ok=True)
        tmp = args.png.with_suffix(".tmp.png")
        fig.savefig(tmp, dpi=110)
        tmp.replace(args.png)  # atomic: a reader never sees half a figure


if __name__ == "__main__":
    main()
