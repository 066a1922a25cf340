r"""Issue 12's sampler table from the committed distillation results: per row (masks x
sampler), each seed's test success (``eval-reproducible.json`` where a run has one, else
``eval.json``) and the means over seeds of test success, energy and
steps to success, and of the 100 fresh validation episodes where a row has them.

    .venv/bin/python scripts/sampler_table.py turn-valve      # or open-door
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

RESULTS = Path(__file__).resolve().parents[1] / "results" / "distill"

ROWS = {
    "turn-valve": [("learned (RGB)", "FCUW", "turn-valve-points-fcua"),
                   ("learned (RGB)", "FCUW without uncertainty weights", "turn-valve-points-fcua-no-uncertainty"),
                   ("learned (RGB)", "FCUW without frame consistency", "turn-valve-points-fcua-no-consistency"),
                   ("learned (RGB)", "random", "turn-valve-points-random"),
                   ("learned (RGB)", "farthest point (fps)", "turn-valve-points-fps"),
                   ("learned (RGB)", "uniform", "turn-valve-points-uniform"),
                   ("true (simulator)", "FCUW", "turn-valve-points-gt-fcua")],
    "open-door": [("learned (RGB-D)", "FCUW", "open-door-points-rgbd"),
                  ("learned (RGB-D)", "FCUW without uncertainty weights", "open-door-points-rgbd-fcua-no-uncertainty"),
                  ("learned (RGB-D)", "FCUW without frame consistency", "open-door-points-rgbd-fcua-no-consistency"),
                  ("learned (RGB-D)", "random", "open-door-points-rgbd-random"),
                  ("learned (RGB-D)", "farthest point (fps)", "open-door-points-rgbd-fps"),
                  ("learned (RGB-D)", "uniform", "open-door-points-rgbd-uniform"),
                  ("learned (RGB)", "FCUW", "open-door-points-fcua"),
                  ("true (simulator)", "FCUW", "open-door-points-gt-fcua")],
}
"""Per task: (masks, sampler, the run folders' name before '-sSEED'). Each task's rows share
one teacher and one protocol (results/distill/README.md)."""


def seeds_of(prefix: str) -> list[tuple[int, Path]]:
    """(seed, folder) of every committed run ``prefix-sN`` with a test evaluation."""
    pat = re.compile(re.escape(prefix) + r"-s(\d+)$")
    found = [(int(m.group(1)), p) for p in RESULTS.iterdir() if (m := pat.match(p.name)) and (p / "eval.json").is_file()]
    return sorted(found)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("task", choices=sorted(ROWS))
    args = ap.parse_args()
    print("| masks | sampler | seeds | test success per seed | mean test success | mean energy | mean steps | "
          "mean success, 100 fresh validation |")
    print("|---|---|---|---|---|---|---|---|")
    for masks, sampler, prefix in ROWS[args.task]:
        runs = seeds_of(prefix)
        if not runs:
            continue
        # eval-reproducible.json: a run's test measured again with the seeded segmenter passes (commit 275193d)
        ev = [json.loads((p / "eval-reproducible.json" if (p / "eval-reproducible.json").is_file() else p / "eval.json")
                         .read_text()) for _, p in runs]
        val = [json.loads((p / "val100.json").read_text())["success_rate"] for _, p in runs if (p / "val100.json").is_file()]
        succ = [e["success_rate"] for e in ev]
        per = " / ".join(f"{100 * s:.0f}" for s in succ)
        v = f"{100 * np.mean(val):.0f} % ({len(val)})" if val else "-"
        print(f"| {masks} | {sampler} | {', '.join(str(s) for s, _ in runs)} | {per} % | {100 * np.mean(succ):.0f} % | "
              f"{np.mean([e['energy'] for e in ev]):.1f} | {np.mean([e['steps_to_success'] for e in ev]):.1f} | {v} |")


if __name__ == "__main__":
    main()
