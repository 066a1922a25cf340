"""Ship the best CSAC policy per task of one or more runs folders for `csac-arm demo`.

Best = highest validation success rate (val.json: sampled objects, never the test ids),
then lowest validation energy, among the 'csac-<init>' trials of each task (in every folder given), each trial's
final policy and, where the run kept one, its best periodic policy (best.pt, with
best_val.json / best_eval.json); the table reports the chosen policy's test evaluation.
Writes src/csac_arm/rl/policies/<task>.pt (actor and provenance only) and the head of
src/csac_arm/rl/policies/README.md (which run, commit and evaluation), keeping its
'## ' sections (the camera policies).

    .venv/bin/python scripts/ship_policies.py runs/cpu --init demo --command "csac-arm reproduce --config configs/cpu.json"
    .venv/bin/python scripts/ship_policies.py runs/cpu-scratch-v2 runs/cpu-scratch-horizon-mean --init scratch
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from csac_arm.common.io import atomic_write_bytes
from csac_arm.rl.export import POLICIES_DIR, ship_policy


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("runs", nargs="+", help="runs folders (RUNS/<task>/csac-<init>/seed<k>)")
    ap.add_argument("--init", default="demo")
    ap.add_argument("--command", default="")
    args = ap.parse_args()
    lines = ["# Shipped policies", "", "The energy-constrained SAC policy per task that `csac-arm demo` runs: the best",
             f"`csac-{args.init}` trial of `{' '.join(args.runs)}` by validation success (sampled objects), then energy;",
             "the numbers are the same trial's held-out test evaluation", "",
             f"Trained by: `{args.command}`", "",
             "| task | run | commit | held-out success | total energy | steps to success | episodes |",
             "|---|---|---|---|---|---|---|"]
    tasks = sorted({p.name for r in args.runs for p in Path(r).iterdir() if (p / f"csac-{args.init}").is_dir()})
    for task in tasks:
        cands = []  # (policy, its validation, its test evaluation)
        for t in sorted(t for r in args.runs for t in (Path(r) / task / f"csac-{args.init}").glob("seed*")):
            for pol, v, e in ((t, "val.json", "eval.json"), (t / "best.pt", "best_val.json", "best_eval.json")):
                if (t / v).exists() and (t / e).exists():
                    cands.append((pol, json.loads((t / v).read_text()), json.loads((t / e).read_text())))
        if not cands:
            continue
        best, _, e = max(cands, key=lambda c: (c[1]["success_rate"], -c[1]["energy"]))  # selected on validation
        prov = ship_policy(best, POLICIES_DIR / f"{task}.pt", note=args.command)
        lines.append(f"| {task} | `{best}` | {prov['git_commit'][:10]} | {100 * e['success_rate']:.0f} % | "
                     f"{e['energy']:.1f} | {e['steps_to_success']:.1f} | {e['eval_episodes']} |")
        print(f"{task}: shipped {best} (test success {100 * e['success_rate']:.0f} %, energy {e['energy']:.1f})")
    readme = POLICIES_DIR / "README.md"
    old = readme.read_text() if readme.exists() else ""
    kept = old[old.index("\n## ") + 1:] if "\n## " in old else ""  # sections this script does not write (camera policies)
    atomic_write_bytes(readme, ("\n".join(lines) + "\n" + ("\n" + kept if kept else "")).encode())


if __name__ == "__main__":
    main()
