"""Drawer success by the cabinet's number of drawers (issue 12).

The generator's cabinets hold 1-3 drawers with identical handles, and only the target's
handle carries the grasp site: a state policy is told which drawer by the target point,
a camera policy sees two or three alike handles and nothing that says which. This splits
any policy file's validation (or test) success by that count.

    .venv/bin/python scripts/by_drawer_count.py POLICY [--split sample-wide] [--episodes 40] [--json OUT]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.policy_file import load_policy
from csac_arm.rl.rollout import run_episode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy")
    ap.add_argument("--split", default="sample-wide", help="objects: sample / sample-wide (validation) or test")
    ap.add_argument("--episodes", type=int, default=40)
    ap.add_argument("--seed", type=int, default=None, help="first episode seed (default: the validation seed)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cfg, policy = load_policy(args.policy)
    if cfg.task != "open-drawer":
        raise SystemExit(f"{args.policy} is a {cfg.task} policy; this splits drawer episodes")
    seed = VALIDATION_SEED if args.seed is None else args.seed
    env = make_env_for(cfg, args.split)
    rows = []
    for k in range(args.episodes):
        st = run_episode(env, policy, seed=seed + k)
        rows.append(dict(seed=seed + k, n_drawers=int(env.unwrapped.scene.obj.params["n_drawers"]),
                         success=bool(st.success)))
    by = {}
    for r in rows:
        by.setdefault(r["n_drawers"], []).append(r["success"])
    out = dict(policy=args.policy, obs=cfg.obs, split=args.split, episodes=args.episodes, first_seed=seed,
               success_rate=float(np.mean([r["success"] for r in rows])),
               by_n_drawers={str(n): dict(episodes=len(v), success_rate=float(np.mean(v))) for n, v in sorted(by.items())},
               rows=rows)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
