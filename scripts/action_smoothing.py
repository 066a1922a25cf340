r"""Does a low-pass filter on the commanded actions save a camera policy energy? (issue 12)

The camera's task-state estimate jitters from frame to frame, and a state policy acting on it
answers every jitter; an exponential moving average of its actions, a_t = alpha u_t +
(1 - alpha) a_{t-1}, is a robot's usual remedy. Runs any policy file on validation episodes
(its run's ``val_split``, seeds from 50000, never the test ids) at each alpha (1: no filter),
the same episodes at every alpha; energy over all episodes and over the successes alone.

    MUJOCO_GL=egl .venv/bin/python scripts/action_smoothing.py src/csac_arm/rl/policies/open-drawer-points.pt \
        --alphas 1 0.6 0.4 --episodes 30 --json results/adapt/action-smoothing.json
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.policy_file import load_policy
from csac_arm.rl.rollout import evaluate


class Smoothed:
    """``policy`` with its actions low-passed: alpha times the new one plus (1 - alpha) the last."""

    def __init__(self, policy, alpha: float):
        if not 0 < alpha <= 1:
            raise ValueError(f"alpha must be in (0, 1], got {alpha}")
        self.policy, self.alpha, self.last = policy, alpha, None

    def reset(self, env) -> None:
        self.policy.reset(env)
        self.last = None

    def act(self, obs) -> np.ndarray:
        u = self.policy.act(obs)
        self.last = u if self.last is None else self.alpha * u + (1 - self.alpha) * self.last
        return self.last.astype(np.float32)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy")
    ap.add_argument("--alphas", type=float, nargs="+", default=[1.0, 0.6, 0.4])
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    cfg, policy = load_policy(args.policy)
    env = make_env_for(cfg, cfg.val_split)
    rows = []
    for a in args.alphas:
        m = evaluate(Smoothed(policy, a), env, args.episodes, seed=VALIDATION_SEED, per_episode=True)
        succ = [e["energy"] for e in m["episodes"] if e["success"]]
        rows.append(dict(alpha=a, success_rate=m["success_rate"], energy=m["energy"],
                         energy_of_successes=float(np.mean(succ)) if succ else float("nan"),
                         steps_to_success=m["steps_to_success"]))
        print(f"alpha {a}: success {m['success_rate']:.2f}, energy {m['energy']:.1f} "
              f"(successes {rows[-1]['energy_of_successes']:.1f}), steps {m['steps_to_success']:.1f}", flush=True)
    if args.json:
        atomic_write_json(args.json, dict(policy=args.policy, episodes=args.episodes, split=cfg.val_split,
                                          first_seed=VALIDATION_SEED, rows=rows))


if __name__ == "__main__":
    main()
