"""Plot point_pendulum_pilot.py's curves.csv files: eval return over env steps, one line per
variant (the mean over its seeds) with the seeds' range shaded.

    .venv/bin/python scripts/plot_pilot_curves.py results/pilots/point-fast/curves.csv \
        results/pilots/point-frozen/curves.csv --out results/pilots/point-frozen/curves.png
"""

from __future__ import annotations

import argparse
import csv
import io
from collections import defaultdict

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from csac_arm.common.io import atomic_write_bytes  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("csv", nargs="+")
    ap.add_argument("--out", required=True)
    ap.add_argument("--variants", nargs="+", default=None, help="only these variants (default: all)")
    args = ap.parse_args()
    curves: dict[str, dict[int, dict[int, float]]] = defaultdict(lambda: defaultdict(dict))  # variant -> seed -> step
    for path in args.csv:
        with open(path) as f:
            for r in csv.DictReader(f):
                if args.variants is None or r["variant"] in args.variants:
                    curves[r["variant"]][int(r["seed"])][int(r["step"])] = float(r["eval_return"])
    if not curves:
        raise SystemExit("no curves: check the files and --variants")
    fig, ax = plt.subplots(figsize=(7, 4))
    for variant, seeds in curves.items():
        steps = sorted(set.intersection(*(set(s) for s in seeds.values())))
        y = np.array([[s[t] for t in steps] for s in seeds.values()])
        line, = ax.plot(steps, y.mean(0), label=f"{variant} ({len(seeds)} seeds)")
        ax.fill_between(steps, y.min(0), y.max(0), color=line.get_color(), alpha=0.15)
    ax.set_xlabel("env steps")
    ax.set_ylabel("eval return (5 episodes)")
    ax.set_title("SAC on PointPendulum-v1 (the angle only in the point cloud)")
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    atomic_write_bytes(args.out, buf.getvalue())


if __name__ == "__main__":
    main()
