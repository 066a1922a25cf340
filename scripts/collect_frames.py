r"""Camera frames with their true task-state labels, for offline estimator fits (issue 14).

Runs an estimated-state policy (``csac-arm distill --predict state``) as DAgger's later
iterations do (the composite acts, with the distillation's action noise) and writes every
step's estimator input (proprioception, part points, mask) with the true estimate target
(``perception.task_estimator.true_estimate_target``) to an ``.npz`` that
``scripts/estimator_refit.py --frames`` reads. Episode seeds are ``--seed`` + k.

    .venv/bin/python scripts/collect_frames.py src/csac_arm/rl/policies/open-drawer-points.pt \
        --split sample-wide --episodes 60 --seed 1000 --out frames-train.npz
"""

from __future__ import annotations

import argparse
import io
import time

import numpy as np

from csac_arm.common.io import atomic_write_bytes
from csac_arm.rl.buffer import ObsAdapter
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.estimate import StateLabelled, load_estimated_policy
from csac_arm.rl.rollout import run_episode


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="an estimated-state policy file")
    ap.add_argument("--split", default="sample-wide")
    ap.add_argument("--object", action="append", default=None, metavar="FILE.json", help="custom object(s)")
    ap.add_argument("--episodes", type=int, default=60)
    ap.add_argument("--seed", type=int, default=0, help="seed of the first episode")
    ap.add_argument("--noise", type=float, default=0.1, help="std of the noise on executed actions (distill's)")
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    cfg, composite = load_estimated_policy(args.policy)
    env = make_env_for(cfg, args.split, objects=tuple(args.object or ()) or None)
    composite.adapt = ObsAdapter(env.observation_space)
    labelled = StateLabelled(composite, beta=0.0, noise=args.noise, rng=np.random.default_rng(args.seed))
    frames: dict[str, list] = {"obs": [], "points": [], "mask": []}
    episode, successes, t0 = [], 0, time.time()

    def record(o, a, r, nxt, term, info):
        for k, v in zip(frames, composite.adapt(o)):
            frames[k].append(v)

    for k in range(args.episodes):
        n = len(frames["obs"])
        ep = run_episode(env, labelled, seed=args.seed + k, on_step=record)
        successes += ep.success
        episode += [k] * (len(frames["obs"]) - n)
        print(f"episode {k}: {'success' if ep.success else 'failure'}, {len(frames['obs'])} frames, "
              f"{time.time() - t0:.0f} s", flush=True)
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.stack(v) for k, v in frames.items()}, labels=np.stack(labelled.labels),
                        episode=np.asarray(episode), success_rate=successes / args.episodes)
    atomic_write_bytes(args.out, buf.getvalue())
    print(f"{args.out}: {len(episode)} frames, {successes} of {args.episodes} episodes succeeded")


if __name__ == "__main__":
    main()
