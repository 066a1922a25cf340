"""Env steps per second: csac_arm's tasks against robosuite's Door, in one run.

What it measures
    Wall-clock steps/s of ``env.step(action)`` with uniform random actions (seeded,
    drawn before timing), control at 20 Hz, for our three tasks with ``state``
    observations (no camera) and ``rgbd`` observations (hand camera 144 x 256: RGB,
    depth and part segmentation, cheap GL settings). Episodes that end are reset
    inside the timed loop, as a training loop would. Each configuration: a warm-up,
    then ``--steps`` timed steps, ``--repeats`` times; the median is reported.
    Then, in the same run, robosuite's Door (Panda, eye-in-hand 144 x 256 RGB + depth,
    cheap GL) is timed the same way by ``robosuite_door.py`` in its own venv
    (robosuite pins numpy < 2), and the ratios are printed.

How to run
    bash benchmarks/robosuite_venv.sh        # once: benchmarks/.robosuite-venv
    .venv/bin/python benchmarks/env_throughput.py [--steps 1000] [--repeats 3] [--json out.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import csac_arm
from csac_arm.common.io import atomic_write_json

HERE = Path(__file__).resolve().parent
ROBOSUITE_PY = HERE / ".robosuite-venv" / "bin" / "python"


def time_env(task: str, obs_mode: str, steps: int, warmup: int = 50, seed: int = 0) -> float:
    env = csac_arm.make_env(task, obs_mode=obs_mode)
    rng = np.random.default_rng(seed)
    actions = rng.uniform(-1, 1, size=(steps + warmup, *env.action_space.shape)).astype(np.float32)
    env.reset(seed=seed)
    for a in actions[:warmup]:
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    t0 = time.perf_counter()
    for a in actions[warmup:]:
        *_, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    elapsed = time.perf_counter() - t0
    env.close()
    return steps / elapsed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--tasks", nargs="+", default=list(csac_arm.ENV_IDS))
    ap.add_argument("--no-robosuite", action="store_true", help="skip the robosuite side")
    ap.add_argument("--json", default=None, help="write all figures to this file")
    args = ap.parse_args()

    ours: dict[str, dict[str, float]] = {}
    for task in args.tasks:
        for mode in ("state", "rgbd"):
            runs = [time_env(task, mode, args.steps, seed=r) for r in range(args.repeats)]
            ours.setdefault(task, {})[mode] = statistics.median(runs)
            print(f"csac_arm {task:12s} {mode:6s} {ours[task][mode]:8.1f} steps/s  (runs: "
                  + ", ".join(f"{x:.1f}" for x in runs) + ")", flush=True)

    result = dict(machine=f"{platform.node()} {platform.processor() or platform.machine()}, "
                          f"{len(__import__('os').sched_getaffinity(0))} cores",
                  python=sys.version.split()[0], steps=args.steps, repeats=args.repeats, csac_arm=ours)
    if not args.no_robosuite:
        if not ROBOSUITE_PY.exists():
            print(f"robosuite venv missing: run `bash {HERE / 'robosuite_venv.sh'}` first", file=sys.stderr)
            return 2
        proc = subprocess.run([str(ROBOSUITE_PY), str(HERE / "robosuite_door.py"), "--steps", str(args.steps),
                               "--repeats", str(args.repeats)], capture_output=True, text=True, check=True)
        rs = json.loads(proc.stdout)
        result["robosuite"] = rs
        no_cam, cam = rs["no_camera_steps_per_s"], rs["camera_steps_per_s"]
        print(f"robosuite Door (Panda)   no camera {no_cam:8.1f} steps/s   camera {cam:8.1f} steps/s")
        ratios = {t: dict(state=v["state"] / no_cam, rgbd=v["rgbd"] / cam) for t, v in ours.items()}
        result["ratios"] = ratios
        print("\n| task | state steps/s | x robosuite (no camera) | rgbd steps/s | x robosuite (camera) |")
        print("|---|---|---|---|---|")
        for t, v in ours.items():
            print(f"| {t} | {v['state']:.0f} | {ratios[t]['state']:.1f}x | {v['rgbd']:.0f} | {ratios[t]['rgbd']:.1f}x |")
        print(f"| robosuite Door | {no_cam:.0f} | 1.0x | {cam:.0f} | 1.0x |")
    if args.json:
        atomic_write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
