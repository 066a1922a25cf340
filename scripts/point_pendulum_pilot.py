"""Does an end-to-end PointNet learn as well with the point run's fast options (issue 11)?

SAC on ``PointPendulum-v1`` (``rl/toy.py``: Pendulum whose angle is seen only through a
point cloud of the rod), each variant and seed a full Trainer run with periodic evaluation,
one after another in this process. The curves (eval return over env steps, per variant and
seed) and each run's wall time go to ``--out``/curves.csv and summary.json. Re-running skips
the runs already in the summary, and resumes one left in ``--out``/runs.

    .venv/bin/python scripts/point_pendulum_pilot.py --out results/pilots/point-fast --seeds 0 1 2 --steps 10000
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import shutil
import statistics

import torch

from csac_arm.common.io import atomic_write_csv, atomic_write_json
from csac_arm.rl.config import POINT_FAST_OPTIONS, AgentConfig, TrainConfig
from csac_arm.rl.trainer import Trainer

VARIANTS = {"default": {}, "fast": POINT_FAST_OPTIONS, "bf16 encoder": dict(encoder_precision="bf16"),
            # SEER: trained end to end to the step, then frozen with stored features; at 0 the
            # PointNet never trains (random features), the control for how much the toy needs it
            "bf16 encoder, frozen at 3k": dict(encoder_precision="bf16", encoder_freeze_step=3000),
            "bf16 encoder, frozen at 0": dict(encoder_precision="bf16", encoder_freeze_step=0)}


def one_run(variant: str, seed: int, steps: int, work: str) -> dict:
    cfg = TrainConfig(task="csac_arm.rl.toy:PointPendulum-v1", obs="points-gt", steps=steps, start_steps=1000,
                      update_after=1000, eval_every=1000, eval_episodes=5, checkpoint_every=10**9,
                      save_buffer=False, seed=seed, agent=AgentConfig(method="sac", **VARIANTS[variant]))
    out = os.path.join(work, f"{variant.replace(' ', '-').replace(',', '')}-s{seed}")
    Trainer(cfg, out, progress=False).train()  # a finished or interrupted run in ``out`` resumes
    with open(os.path.join(out, "progress.csv")) as f:
        rows = list(csv.DictReader(f))
    evals = [(int(r["step"]), float(r["eval_ret"])) for r in rows if r["kind"] == "eval"]
    return dict(variant=variant, seed=seed, steps=steps, wall_s=float(rows[-1]["wall_s"]), evals=evals)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=10_000)
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS))
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    os.makedirs(args.out, exist_ok=True)
    path = os.path.join(args.out, "summary.json")
    runs = json.load(open(path))["runs"] if os.path.exists(path) else []
    work = os.path.join(args.out, "runs")
    for seed in args.seeds:
        for v in args.variants:
            if any(r["variant"] == v and r["seed"] == seed and r["steps"] == args.steps for r in runs):
                continue
            runs.append(one_run(v, seed, args.steps, work))
            print(f"{v} seed {seed}: final eval return {runs[-1]['evals'][-1][1]:.0f}, "
                  f"{runs[-1]['wall_s']:.0f} s", flush=True)
            atomic_write_json(path, dict(task="PointPendulum-v1", method="sac", variants=VARIANTS, runs=runs))
    shutil.rmtree(work, ignore_errors=True)
    atomic_write_csv(os.path.join(args.out, "curves.csv"),
                     [dict(variant=r["variant"], seed=r["seed"], step=s, eval_return=round(ret, 2))
                      for r in runs for s, ret in r["evals"]])
    for v in VARIANTS:
        rs = [r for r in runs if r["variant"] == v]
        if rs:
            last = [statistics.mean(ret for _, ret in r["evals"][-3:]) for r in rs]
            print(f"{v}: mean of the last three evaluations per seed {[round(x) for x in last]}, "
                  f"wall {statistics.median(r['wall_s'] for r in rs):.0f} s (median)")


if __name__ == "__main__":
    main()
