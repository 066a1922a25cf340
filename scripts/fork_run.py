r"""Fork a training run from one of its checkpoints into a new folder (``csac_arm.rl.extend.fork_run``),
with a longer run and/or a budget that changes only after the checkpoint, e.g. issue 10's valve
final budget at 0.85x S instead of 0.88x S from the run's 120k snapshot (``snapshot_every``):

    .venv/bin/python scripts/fork_run.py \
        runs/cpu-scratch-valve-feasible88-180k/turn-valve/csac-scratch/seed1/checkpoint-120003.pt \
        runs/NEW/turn-valve/csac-scratch/seed1 --budget '[[0, 0.06], [37500, 0.01195], [75000, 0.01105], [124500, 0.01016]]'
    csac-arm --threads 1 reproduce --config configs/NEW.json --runs runs/NEW --backend local

It prints the fields the new experiment config must give (steps, budget), which the trainer
checks against the forked folder; the fork is refused where the new budget differs from the
run's at or before the checkpoint's step.
"""

from __future__ import annotations

import argparse
import json

from csac_arm.rl.extend import fork_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="a run's checkpoint.pt or snapshot checkpoint-<step>.pt")
    ap.add_argument("out", help="a new folder for the forked run")
    ap.add_argument("--steps", type=int, help="the forked run's env steps (default: the run's)")
    ap.add_argument("--budget", type=json.loads, help="[[start, theta], ...] in the run's units")
    args = ap.parse_args()
    cfg = fork_run(args.checkpoint, args.out, steps=args.steps, budget=args.budget)
    print(json.dumps({"steps": cfg["steps"], "budget": cfg["agent"]["budget"]}))


if __name__ == "__main__":
    main()
