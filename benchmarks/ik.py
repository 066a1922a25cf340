"""The IK (issue 15): env step time in ee_delta against joint_delta, and the scripted
oracle in both control modes on held-out episodes.

Run it once per source tree to compare IKs, e.g. the mink IK (this tree) beside the old
damped least squares (a worktree of an older commit on PYTHONPATH):

    .venv/bin/python benchmarks/ik.py --episodes 50 --json new.json
    git worktree add /tmp/old b4865ac
    PYTHONPATH=/tmp/old/src .venv/bin/python benchmarks/ik.py --episodes 50 --json old.json

Step time: random actions (fixed seed) on one held-out object per task, only the
``step`` calls timed, median over repeats of ``--steps`` steps, the two modes interleaved.
Oracle: ``ScriptedOracle()`` on held-out (test split) episodes with seeds 7200, 7201, ...
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import csac_arm  # noqa: E402
from csac_arm.common.episodes import summarise  # noqa: E402
from csac_arm.common.io import atomic_write_json  # noqa: E402
from csac_arm.envs import make_env  # noqa: E402
from csac_arm.envs.oracle import ScriptedOracle  # noqa: E402
from csac_arm.rl.rollout import run_episode  # noqa: E402

TASKS = ("open-door", "open-drawer", "turn-valve")
MODES = ("joint_delta", "ee_delta")
SEED = 7200


def step_time(env, steps: int, rng: np.random.Generator) -> float:
    """Mean seconds per ``step`` over ``steps`` random-action steps."""
    env.reset(seed=int(rng.integers(1 << 30)))
    spent = 0.0
    for _ in range(steps):
        a = rng.uniform(-1.0, 1.0, size=env.action_space.shape)
        t0 = time.perf_counter()
        _, _, term, trunc, _ = env.step(a)
        spent += time.perf_counter() - t0
        if term or trunc:
            env.reset(seed=int(rng.integers(1 << 30)))
    return spent / steps


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--episodes", type=int, default=50)
    p.add_argument("--steps", type=int, default=300)
    p.add_argument("--repeats", type=int, default=5)
    p.add_argument("--parts", default="timing,oracle", help="comma-separated: timing, oracle")
    p.add_argument("--json", default=None)
    args = p.parse_args()
    parts = set(args.parts.split(","))
    out = {"source": os.path.dirname(csac_arm.__file__), "machine": platform.processor() or platform.machine(),
           "episodes": args.episodes, "step_ms": {}, "oracle": {}}
    rng = np.random.default_rng(0)
    for task in TASKS:
        envs = {m: make_env(task, split="test", control_mode=m) for m in MODES}
        print(task, flush=True)
        if "timing" in parts:
            times = {m: [] for m in MODES}
            for _ in range(args.repeats):  # interleaved, so that both modes see the same machine
                for m in MODES:
                    times[m].append(step_time(envs[m], args.steps, rng))
            med = {m: 1e3 * statistics.median(times[m]) for m in MODES}
            out["step_ms"][task] = dict(med, ratio=med["ee_delta"] / med["joint_delta"])
            print(f"  step {med['joint_delta']:.3f} ms joint_delta, {med['ee_delta']:.3f} ms ee_delta "
                  f"({med['ee_delta'] / med['joint_delta']:.2f}x)", flush=True)
        for m in MODES if "oracle" in parts else ():
            t0 = time.perf_counter()
            eps = [run_episode(envs[m], ScriptedOracle(), seed=SEED + k) for k in range(args.episodes)]
            wall = time.perf_counter() - t0
            row = summarise(eps)  # energy over all episodes, steps to success over the successful ones
            row["ms_per_step"] = 1e3 * wall / sum(e.steps for e in eps)
            out["oracle"][f"{task}/{m}"] = row
            print(f"  oracle {m}: success {100 * row['success_rate']:.0f} %, steps to success "
                  f"{row['steps_to_success']:.1f}, energy {row['energy']:.1f}, {row['ms_per_step']:.2f} ms/step "
                  "(env + oracle)", flush=True)
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
