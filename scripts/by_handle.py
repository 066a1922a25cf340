"""Success on the generator's drawers (or doors) whose handle matches a filter (issue 14).

The policies' failures on foreign objects look like failures on a corner of the generator's
own ranges (a bar close to its face, a bare front). This draws sampled object ids of a split,
keeps the first N whose handle matches (kind, standoff range, bare front), and runs a policy
file, or the scripted oracle, on exactly those objects: episode k on object k, seed
``--seed`` + k. Validation objects only (a sampled split, never the test ids).

    .venv/bin/python scripts/by_handle.py POLICY|oracle --task open-drawer --split sample-wide \
        --kind bar --standoff 0 0.025 [--bare yes|no] [--episodes 20] [--json OUT]
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from csac_arm.common.episodes import summarise
from csac_arm.common.io import atomic_write_json
from csac_arm.envs.objects import SPLIT_FAMILY, draw_instance, make_object
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.rollout import env_horizon, run_episode

CATEGORY = {"open-drawer": "drawer", "open-door": "door"}


def matching_ids(category: str, split: str, n: int, kind: str | None, standoff: tuple[float, float] | None,
                 bare: bool | None, seed: int) -> list[int]:
    """The first ``n`` ids drawn (generator seeded with ``seed``) whose object matches."""
    if not split.startswith("sample"):
        raise SystemExit(f"--split must be a sampled split (validation objects), got {split!r}")
    rng, ids = np.random.default_rng(seed), []
    for _ in range(200 * n):
        i = draw_instance(split, rng)
        p = make_object(category, i, family=SPLIT_FAMILY[split]).params
        if ((kind is None or p["handle_type"] == kind)
                and (standoff is None or standoff[0] <= p["standoff"] <= standoff[1])
                and (bare is None or p.get("bare", False) == bare)):
            ids.append(i)
            if len(ids) == n:
                return ids
    raise SystemExit(f"fewer than {n} of {200 * n} {split} {category} objects match the filter")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="a policy file, or 'oracle' (the scripted oracle; needs --task)")
    ap.add_argument("--task", default=None, choices=list(CATEGORY), help="the policy's task (default: its file's)")
    ap.add_argument("--split", default="sample-wide")
    ap.add_argument("--kind", default=None, choices=["bar", "knob", "u"])
    ap.add_argument("--standoff", type=float, nargs=2, default=None, metavar=("LO", "HI"),
                    help="the grasped section's distance in front of its face (m)")
    ap.add_argument("--bare", default=None, choices=["yes", "no"], help="drawers: a bare front (sample-wider only)")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=VALIDATION_SEED, help="seeds the object draw and the episodes")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if args.policy == "oracle":
        from csac_arm.envs import make_env
        from csac_arm.envs.oracle import ScriptedOracle

        if args.task is None:
            raise SystemExit("the oracle needs --task")
        task, policy, env = args.task, ScriptedOracle(), make_env(args.task, split=args.split)
    else:
        from csac_arm.rl.env_factory import make_env_for
        from csac_arm.rl.policy_file import load_policy

        cfg, policy = load_policy(args.policy)
        if args.task is not None and args.task != cfg.task:
            raise SystemExit(f"{args.policy} is a {cfg.task} policy, not {args.task}")
        task, env = cfg.task, make_env_for(cfg, args.split)
    if task not in CATEGORY:
        raise SystemExit(f"{task}: only drawers and doors have handles")
    bare = None if args.bare is None else args.bare == "yes"
    ids = matching_ids(CATEGORY[task], args.split, args.episodes, args.kind,
                       None if args.standoff is None else tuple(args.standoff), bare, args.seed)
    eps = [run_episode(env, policy, seed=args.seed + k, options={"instance_id": i}) for k, i in enumerate(ids)]
    out = dict(policy=args.policy, task=task, split=args.split, kind=args.kind, standoff=args.standoff, bare=args.bare,
               first_seed=args.seed, **summarise(eps, horizon=env_horizon(env)),
               episodes=[e.as_dict() for e in eps])
    print(json.dumps({k: v for k, v in out.items() if k != "episodes"}, indent=1))
    if args.json:
        atomic_write_json(args.json, out)


if __name__ == "__main__":
    main()
