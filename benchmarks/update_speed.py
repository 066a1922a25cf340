"""Time of one gradient update: constrained SAC (4 critics) against Stable-Baselines3's SAC.

What it measures
    Wall-clock of one full update with the paper's sizes: observation 142, action 8,
    batch 256, 2 x 256 networks. csac_arm's CSAC update: reward and cost twin critics
    (one 4-member batched ensemble with layer norm), actor, temperature, multiplier,
    Polyak targets; the cost side reads the sampled action, and in a second variant mu's
    smoothed action (cost_action 'mean', cost_smoothing 0.2: the shipped recipes').
    SB3's SAC update: ``SAC.train(gradient_steps=1, batch_size=256)`` with net_arch
    [256, 256] and 2 critics, its replay buffer filled with random data. csac_arm's in
    float32 eager, float32 with torch.compile (AgentConfig compile=True: the default of
    runs of at least 20k steps), and, on a CPU with native bfloat16 (AMX/AVX-512 BF16),
    under bfloat16 autocast, eager and compiled, with fused Adam (the default) and with
    the foreach Adam it replaced. Both on CPU with the same torch thread count,
    alternating in rounds so that machine noise hits both alike; the median per update
    and the ratio are reported.

How to run
    .venv/bin/pip install "stable-baselines3>=2.3"     # the [bench] extra
    .venv/bin/python benchmarks/update_speed.py [--updates 200] [--rounds 5] [--threads 2]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time

import gymnasium as gym
import numpy as np
import torch

from csac_arm.common.io import atomic_write_json
from csac_arm.common.precision import cpu_has_bf16
from csac_arm.rl.agent import Agent, AgentConfig
from csac_arm.rl.buffer import ReplayBuffer

OBS, ACT, BATCH = 142, 8, 256
RECIPE_COST_SIDE = dict(cost_action="mean", cost_smoothing=0.2)
"""The shipped recipes' cost side (configs/*.json), for the variants that time it (also train_throughput.py)."""


def make_csac(method: str = "csac", precision: str = "fp32", compile: bool = False, adam: str = "fused",
              cost_action: str = "sampled"):
    rng = np.random.default_rng(0)
    cost = RECIPE_COST_SIDE if cost_action == "mean" else dict(cost_action=cost_action)
    agent = Agent(OBS, ACT, AgentConfig(method=method, precision=precision, compile=compile, **cost))
    if adam == "foreach":  # the optimiser before fused Adam, for the side-by-side ratio
        for name in ("critic_opt", "actor_opt", "alpha_opt"):
            opt = getattr(agent, name)
            setattr(agent, name, torch.optim.Adam(opt.param_groups[0]["params"], lr=opt.param_groups[0]["lr"],
                                                  foreach=True))
    buf = ReplayBuffer(10_000, OBS, ACT)
    for _ in range(10_000):
        buf.add((rng.normal(size=OBS), None, None), rng.uniform(-1, 1, ACT), rng.normal(), abs(rng.normal()) * 0.05,
                (rng.normal(size=OBS), None, None), False)
    return lambda step: agent.update(buf.sample(BATCH, rng), step)


def make_sb3():
    from stable_baselines3 import SAC

    class Dummy(gym.Env):
        observation_space = gym.spaces.Box(-np.inf, np.inf, (OBS,), np.float32)
        action_space = gym.spaces.Box(-1, 1, (ACT,), np.float32)

        def reset(self, *, seed=None, options=None):
            return np.zeros(OBS, np.float32), {}

        def step(self, a):
            return np.zeros(OBS, np.float32), 0.0, False, False, {}

    model = SAC("MlpPolicy", Dummy(), batch_size=BATCH, buffer_size=10_000, learning_starts=0,
                policy_kwargs=dict(net_arch=[256, 256]), device="cpu", verbose=0, seed=0)
    rng = np.random.default_rng(0)
    for _ in range(10_000):
        model.replay_buffer.add(rng.normal(size=(1, OBS)), rng.normal(size=(1, OBS)), rng.uniform(-1, 1, (1, ACT)),
                                np.array([rng.normal()]), np.array([False]), [{}])
    model._logger = __import__("stable_baselines3.common.logger", fromlist=["configure"]).configure(None, [])
    return lambda step: model.train(gradient_steps=1, batch_size=BATCH)


def time_it(fn, n: int) -> float:
    t0 = time.perf_counter()
    for i in range(n):
        fn(i)
    return (time.perf_counter() - t0) / n


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--updates", type=int, default=200, help="updates per round")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    fns = {"csac fp32 eager": make_csac("csac"),
           "csac fp32 compiled": make_csac("csac", "fp32", True),  # the default of runs >= 20k steps
           "csac fp32 compiled, mean cost": make_csac("csac", "fp32", True, cost_action="mean"),
           "sac fp32 compiled": make_csac("sac", "fp32", True)}
    if cpu_has_bf16():  # without native bf16 (AVX2 only) autocast is several times slower: not timed
        fns |= {"csac bf16 eager": make_csac("csac", "bf16"),
                "csac bf16 compiled, foreach adam": make_csac("csac", "bf16", True, adam="foreach"),
                "csac bf16 compiled": make_csac("csac", "bf16", True),
                "sac bf16 compiled": make_csac("sac", "bf16", True)}
    fns["sb3 sac"] = make_sb3()
    for fn in fns.values():  # warm-up (and compile)
        time_it(fn, 20)
    times = {k: [] for k in fns}
    for _ in range(args.rounds):
        for k, fn in fns.items():
            times[k].append(1000 * time_it(fn, args.updates))
    med = {k: statistics.median(v) for k, v in times.items()}
    print(f"one update, batch {BATCH}, obs {OBS}, action {ACT}, torch threads {args.threads} "
          f"(median of {args.rounds} rounds x {args.updates} updates)")
    for k, v in med.items():
        print(f"  {k:28s} {v:7.2f} ms   (rounds: " + ", ".join(f"{x:.2f}" for x in times[k]) + ")")
    ratio = {k: v / med["sb3 sac"] for k, v in med.items()}
    print("ratio to sb3 sac: " + ", ".join(f"{k} {v:.2f}x" for k, v in ratio.items()))
    if args.json:
        atomic_write_json(args.json, dict(median_ms=med, rounds_ms=times, ratio=ratio, threads=args.threads))
    return 0


if __name__ == "__main__":
    sys.exit(main())
