r"""How much a state policy loses to an error on its target point (issue 12).

Runs a state policy file on validation episodes (its run's ``val_split``, seeds from 50020:
never the test ids) with ``rl.target_noise.TargetNoise`` at each given std: a per-episode
bias on the target point it reads, grown with the distance (twice as large 30 cm away), the
kind of error the camera's estimate makes. The same episodes at every level.

    .venv/bin/python scripts/target_noise_sensitivity.py src/csac_arm/rl/policies/open-drawer.pt \
        --stds 0 0.007 0.013 0.02 --episodes 100 --json results/distill/target-noise/open-drawer.json
"""

from __future__ import annotations

import argparse

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.rollout import AgentPolicy, evaluate
from csac_arm.rl.target_noise import TargetNoise

FIRST_SEED = 50020


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="a state-observation policy file")
    ap.add_argument("--stds", type=float, nargs="+", default=[0.0, 0.007, 0.013, 0.02], help="bias std (m) at the handle")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--split", default=None, help="validation split (default the policy's run's val_split)")
    ap.add_argument("--noise-seed", type=int, default=0, help="seed of the biases")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cfg, agent = load_agent(args.policy)
    if cfg.obs != "state":
        raise SystemExit(f"{args.policy} observes {cfg.obs!r}; the target noise perturbs a state observation")
    split = args.split or cfg.val_split
    if split == "test":
        raise SystemExit("a sensitivity study reads validation objects, never the test ids")
    rows = []
    for std in args.stds:
        env = TargetNoise(make_env_for(cfg, split), std, args.noise_seed)
        m = evaluate(AgentPolicy(agent), env, args.episodes, seed=FIRST_SEED)
        rows.append(dict(std_m=std, success_rate=m["success_rate"], energy=m["energy"],
                         steps_to_success=m["steps_to_success"]))
        print(rows[-1], flush=True)
    if args.json:
        atomic_write_json(args.json, dict(policy=args.policy, split=split, first_seed=FIRST_SEED,
                                          episodes=args.episodes, noise_seed=args.noise_seed, rows=rows))


if __name__ == "__main__":
    main()
