r"""Continue a training run to more env steps in a new folder (``csac_arm.rl.extend``), e.g.
issue 10's valve seed 1 from 150k to 250k steps:

    .venv/bin/python scripts/extend_run.py runs/cpu-scratch-horizon-lr3-smooth/turn-valve/csac-scratch/seed1 \
        runs/cpu-scratch-horizon-lr3-smooth-250k/turn-valve/csac-scratch/seed1 --steps 250000
    csac-arm --threads 1 reproduce --config configs/cpu-scratch-horizon-lr3-smooth-250k.json \
        --runs runs/cpu-scratch-horizon-lr3-smooth-250k --backend local

It prints the fields the new experiment config must give (steps, and a fractional budget
rescaled to the same env steps), which the trainer checks against the copied run.
"""

from __future__ import annotations

import argparse
import json

from csac_arm.rl.extend import extend_run


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("run", help="a run folder (checkpoint.pt, config.json)")
    ap.add_argument("out", help="a new folder for the longer run")
    ap.add_argument("--steps", type=int, required=True, help="the longer run's env steps")
    args = ap.parse_args()
    cfg = extend_run(args.run, args.out, args.steps)
    print(json.dumps({"steps": cfg["steps"], "budget": cfg["agent"]["budget"]}))


if __name__ == "__main__":
    main()
