"""Does collecting from several environments at once help on this machine?

Measures, side by side in one process (interleaved repeats, medians):
- collection only: env steps/s of the policy acting in num_envs envs (one batched policy
  pass per vector step), no updates;
- training: env steps/s of `Trainer` with updates_per_step = 1 (constrained SAC, state obs,
  batch 256), for each num_envs.

    .venv/bin/python benchmarks/collection.py [--envs 1 2 4] [--steps 1200] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import tempfile
import time

import numpy as np
import torch

os.environ.setdefault("MUJOCO_GL", "egl")

from csac_arm.common.io import atomic_write_json  # noqa: E402
from csac_arm.rl.agent import AgentConfig  # noqa: E402
from csac_arm.rl.config import TrainConfig  # noqa: E402
from csac_arm.rl.trainer import Trainer  # noqa: E402


def collect_rate(n: int, steps: int) -> float:
    cfg = TrainConfig(task="open-drawer", steps=10, eval_every=0, num_envs=n, start_steps=0)
    tmp = tempfile.mkdtemp()
    try:
        t = Trainer(cfg, tmp, progress=False)
        obs = [e.reset(seed=i)[0] for i, e in enumerate(t.envs)]
        t0 = time.perf_counter()
        done = 0
        while done < steps:
            acts = t.agent.act_batch(np.stack([t.adapt(o)[0] for o in obs]))
            for i, e in enumerate(t.envs):
                obs[i], _, term, trunc, _ = e.step(acts[i])
                if term or trunc:
                    obs[i] = e.reset()[0]
            done += n
        return done / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(tmp)


def train_rate(n: int, steps: int) -> float:
    cfg = TrainConfig(task="open-drawer", steps=steps, eval_every=0, num_envs=n, start_steps=0, update_after=256,
                      checkpoint_every=10**9, save_buffer=False, agent=AgentConfig(method="csac"))
    tmp = tempfile.mkdtemp()
    try:
        t = Trainer(cfg, tmp, progress=False)
        t0 = time.perf_counter()
        t.train()
        return steps / (time.perf_counter() - t0)
    finally:
        shutil.rmtree(tmp)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--envs", type=int, nargs="+", default=[1, 2, 4])
    ap.add_argument("--steps", type=int, default=1200)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    collect_rate(1, 200)  # warm-up: first model compile, first GL/torch calls
    col = {n: [] for n in args.envs}
    tr = {n: [] for n in args.envs}
    for _ in range(args.repeats):
        for n in args.envs:
            col[n].append(collect_rate(n, args.steps))
            tr[n].append(train_rate(n, args.steps))
    res = dict(machine=f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch threads "
                       f"{torch.get_num_threads()}", steps=args.steps, repeats=args.repeats,
               collection_steps_per_s={n: float(np.median(v)) for n, v in col.items()},
               training_steps_per_s={n: float(np.median(v)) for n, v in tr.items()})
    base_c, base_t = res["collection_steps_per_s"][args.envs[0]], res["training_steps_per_s"][args.envs[0]]
    print(f"{res['machine']}; medians of {args.repeats} interleaved repeats, {args.steps} env steps each")
    print("| num_envs | collection steps/s | ratio | training steps/s (UTD 1) | ratio |\n|---|---|---|---|---|")
    for n in args.envs:
        c, t = res["collection_steps_per_s"][n], res["training_steps_per_s"][n]
        print(f"| {n} | {c:.0f} | {c / base_c:.2f}x | {t:.1f} | {t / base_t:.2f}x |")
    if args.json:
        atomic_write_json(args.json, res)


if __name__ == "__main__":
    main()
