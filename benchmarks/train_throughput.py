"""Whole-run throughput (issue 11): env steps per second of a demo-seeded CSAC state run
with UTD 1, collection, updates and periodic evaluation included, in float32 eager, float32
with torch.compile (the default of runs >= 20k steps) and, on a CPU with native bfloat16,
bfloat16 + torch.compile (precision 'bf16', compile True), side by side. ``--cost-action
mean`` runs the shipped recipes' cost side (cost_action 'mean', cost_smoothing 0.2).

Each variant trains ``--steps`` env steps on open-drawer from a small demonstration file
(made once by the scripted oracle, not timed), evaluating 5 episodes every ``--steps / 2``
steps. Compiling happens on a short warm-up run first (inductor's cache then serves the
timed run, as it serves every run after the first on a machine), so the figure is the
steady rate a user sees in a long run; the compile time itself is printed too.

    .venv/bin/python benchmarks/train_throughput.py [--steps 3000] [--repeats 2] [--threads 2] [--json out.json]

``--obs points-gt`` (or ``points``) measures an end-to-end point-cloud run instead: CSAC from
scratch on open-drawer (no demonstrations: random actions and no updates for the first 300
steps, then UTD 1 at batch 256, the PointNet trained by the critic loss; no periodic
evaluation), the paths of ``POINT_VARIANTS`` side by side (``--point-variants`` picks some);
the rate is the updating phase's.

    .venv/bin/python benchmarks/train_throughput.py --obs points-gt --steps 450 --repeats 2 --threads 1 \
        [--point-variants amax bf16-encoder fast frozen]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import tempfile
import time

import torch

os.environ.setdefault("MUJOCO_GL", "egl")

from pointnet_update import AmaxPointNet  # noqa: E402  (this folder's: the pool before 2026-12-24)
from update_speed import RECIPE_COST_SIDE  # noqa: E402  (this folder's)

import csac_arm.rl.agent as agent_module  # noqa: E402
from csac_arm.common.io import atomic_write_json  # noqa: E402
from csac_arm.common.precision import cpu_has_bf16  # noqa: E402
from csac_arm.rl.config import COST_ACTIONS, POINT_FAST_OPTIONS, AgentConfig, TrainConfig  # noqa: E402
from csac_arm.rl.demos import write_demos  # noqa: E402
from csac_arm.rl.env_factory import make_env_for  # noqa: E402
from csac_arm.rl.trainer import Trainer  # noqa: E402

VARIANTS = {"fp32 eager": dict(precision="fp32", compile=False), "fp32 compiled": dict(precision="fp32", compile=True)}
BF16_VARIANTS = {"bf16 compiled": dict(precision="bf16", compile=True)}  # timed only on a CPU with native bf16
POINT_WARMUP = 300  # > the batch size (256): updates need that many transitions
POINT_VARIANTS = {"fp32 eager": dict(precision="fp32", compile=False),
                  "amax": dict(precision="fp32", compile=False, amax=True),
                  "bf16-encoder": dict(precision="fp32", compile=False, encoder_precision="bf16"),
                  "fast": dict(precision="fp32", compile=False, **POINT_FAST_OPTIONS),
                  "frozen": dict(precision="fp32", compile=False, encoder_precision="bf16",
                                 encoder_freeze_step=POINT_WARMUP)}
"""The point run's paths: float32 eager (the default), its PointNet pool as before 2026-12-24
('amax'), the PointNet in bfloat16, all three fast options (``POINT_FAST_OPTIONS``), and the
PointNet frozen from the first update with stored features (``encoder_freeze_step``, SEER: the
rate of a run's steps after its freeze)."""


def run(demos: str | None, steps: int, agent: dict, obs: str = "state"):
    """env steps/s of one run; a point-cloud run (no demos) acts at random without updates for
    its first POINT_WARMUP steps and has no periodic evaluation: for it (updating phase's rate,
    random phase's rate), timed from the episode end at POINT_WARMUP (a multiple of the
    drawer's 100-step episodes; the random phase's time includes the trainer's start)."""
    agent = dict(agent)
    amax = agent.pop("amax", False)
    if demos:
        kw = dict(demos=demos, eval_every=steps // 2, eval_episodes=5)
    else:
        kw = dict(start_steps=POINT_WARMUP, update_after=POINT_WARMUP, eval_every=0)
    cfg = TrainConfig(task="open-drawer", obs=obs, steps=steps, checkpoint_every=10**9, save_buffer=False, **kw,
                      agent=AgentConfig(method="csac", cost_estimate="deterministic", **agent))
    tmp = tempfile.mkdtemp()
    before = agent_module.PointNet
    agent_module.PointNet = AmaxPointNet if amax else before
    try:
        t = Trainer(cfg, tmp, progress=False)
        t0 = time.perf_counter()
        t.train()
        if demos:
            return steps / (time.perf_counter() - t0)
        at_warmup = next(r["wall_s"] for r in t.rows if r["kind"] == "train" and r["step"] == POINT_WARMUP)
        return (steps - POINT_WARMUP) / (t.wall_s - at_warmup), POINT_WARMUP / at_warmup
    finally:
        agent_module.PointNet = before
        shutil.rmtree(tmp)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    ap.add_argument("--obs", choices=("state", "points-gt", "points"), default="state")
    ap.add_argument("--point-variants", nargs="+", choices=list(POINT_VARIANTS), default=list(POINT_VARIANTS),
                    help="--obs points*: the paths to time beside 'fp32 eager'")
    ap.add_argument("--cost-action", choices=COST_ACTIONS, default="sampled",
                    help="the state run's AgentConfig.cost_action ('mean' with cost_smoothing 0.2: the shipped recipes')")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    if args.obs != "state":
        return points_main(args)
    tmp = tempfile.mkdtemp()
    try:
        demos = os.path.join(tmp, "demos.npz")
        cfg = TrainConfig(task="open-drawer")
        write_demos(demos, make_env_for(cfg, "sample"), episodes=20, noise=0.1, seed=0,
                    meta=dict(task="open-drawer", obs="state", control_mode="joint_delta", split="sample"), progress=False)
        variants = VARIANTS | (BF16_VARIANTS if cpu_has_bf16() else {})
        if args.cost_action == "mean":
            variants = {k: dict(v, **RECIPE_COST_SIDE) for k, v in variants.items()}
        compile_s = {}
        for name, agent in variants.items():  # warm-up; with compile: compiling
            t0 = time.perf_counter()
            run(demos, 300, agent)
            compile_s[name] = time.perf_counter() - t0
        rates = {k: [] for k in variants}
        for _ in range(args.repeats):
            for name, agent in variants.items():
                rates[name].append(run(demos, args.steps, agent))
    finally:
        shutil.rmtree(tmp)
    med = {k: statistics.median(v) for k, v in rates.items()}
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch threads {args.threads}"
    print(f"{machine}; cost_action {args.cost_action}; {args.steps} env steps per run, medians of {args.repeats} "
          "interleaved repeats")
    print("| path | env steps/s | vs fp32 eager | first 300-step run (s, incl. compile) |\n|---|---|---|---|")
    for k, v in med.items():
        print(f"| {k} | {v:.1f} | {v / med['fp32 eager']:.2f}x | {compile_s[k]:.1f} |")
    if args.json:
        atomic_write_json(args.json, dict(machine=machine, cost_action=args.cost_action, steps=args.steps,
                                          repeats=args.repeats, steps_per_s=med,
                                          all=rates, warmup_s=compile_s))


def points_main(args) -> None:
    """``--obs points-gt|points``: an end-to-end point-cloud run, each of ``POINT_VARIANTS``.
    The rate is that of the updating phase, the steps after POINT_WARMUP random ones, timed
    within the run (until 2026-12-25 it was the run's time less a separate POINT_WARMUP-step
    run's, which a path as fast as the random phase could not resolve); the random phase's rate
    printed is the median over all the runs' random phases."""
    if args.steps <= POINT_WARMUP:
        raise SystemExit(f"--steps must exceed the {POINT_WARMUP} warm-up steps of a point-cloud run")
    variants = {k: POINT_VARIANTS[k] for k in dict.fromkeys(["fp32 eager", *args.point_variants])}
    rates, warm = {k: [] for k in variants}, []
    for _ in range(args.repeats):
        for name, agent in variants.items():
            rate, warm_rate = run(None, args.steps, agent, args.obs)
            rates[name].append(rate)
            warm.append(warm_rate)
    warm_s = POINT_WARMUP / statistics.median(warm)
    med = {k: statistics.median(v) for k, v in rates.items()}
    base = med["fp32 eager"]
    machine = f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, torch threads {args.threads}"
    print(f"{machine}; obs {args.obs}, CSAC from scratch, UTD 1, {args.steps - POINT_WARMUP} updating env steps per "
          f"run after {POINT_WARMUP} random ones ({POINT_WARMUP / warm_s:.1f} env steps/s), medians of "
          f"{args.repeats} interleaved repeats")
    print("| path | env steps/s, updating | vs fp32 eager (the default) |\n|---|---|---|")
    for k, v in med.items():
        print(f"| {k} | {v:.2f} | {v / base:.2f}x |")
    if args.json:
        atomic_write_json(args.json, dict(machine=machine, obs=args.obs, steps=args.steps, warmup=POINT_WARMUP,
                                          warmup_steps_per_s=POINT_WARMUP / warm_s, repeats=args.repeats,
                                          steps_per_s=med, all=rates))


if __name__ == "__main__":
    main()
