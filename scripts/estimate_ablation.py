r"""Which estimated field costs an estimated-state camera policy its success (issue 14).

An estimated-state policy (``csac-arm distill --predict state``) is its state teacher acting
on the camera's estimate of the task state. This script runs it with chosen fields of that
estimate replaced by the simulator's true values (a diagnostic: the true values are no
policy's input), so that the success each replacement restores says which part of the
estimate the failures come from. ``--gt-masks`` also swaps the learned segmenter for the
simulator's part masks (the estimator then reads true part clouds), which separates the
segmenter's errors from the estimator's.

Fields (``task_state``'s layout): ``target`` (the target point, and the target relative to
the tool in observation version 2), ``quat`` (the grasp frame), ``axis``, ``anchor``, ``qpg``
(joint position, progress, goal). Each ``--replace`` is one condition, comma-joined fields
replaced together; ``none`` is the policy as shipped. ``--hide PART`` (repeatable) removes a
part's sampled points from what the estimator reads, as if it were out of view (what it leans on:
e.g. ``--hide cabinet`` on generated drawers asks whether a carcass-less front is out of its reach).

    .venv/bin/python scripts/estimate_ablation.py src/csac_arm/rl/policies/open-drawer-points.pt \
        --object examples/foreign/playground_cabinet.json --episodes 20 \
        --replace none --replace target --replace target,quat --json ablation.json
"""

from __future__ import annotations

import argparse
import dataclasses
import time

from csac_arm.common.io import atomic_write_json
from csac_arm.envs import TASK_STATE_DIM
from csac_arm.envs.objects import PART_CLASSES
from csac_arm.perception.sampling import OBJECT_PARTS
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.estimate import load_estimated_policy
from csac_arm.rl.rollout import evaluate

FIELDS = {"target": (0, 1, 2, 16, 17, 18), "quat": (3, 4, 5, 6), "axis": (7, 8, 9), "anchor": (10, 11, 12),
          "qpg": (13, 14, 15), "depths": (19, 20)}
"""Indices of each field in ``task_state`` (``TASK_STATE_DIM``: 16 numbers, 19 in observation
version 2, whose last three are the target relative to the tool, replaced with the target; 21
in version 3, whose last two are the grasp depths)."""


def field_indices(spec: str, dim: int) -> list[int]:
    """'target,quat' -> the task-state indices to replace ('none': no index)."""
    names = [] if spec == "none" else spec.split(",")
    unknown = [n for n in names if n not in FIELDS]
    if unknown:
        raise ValueError(f"unknown field(s) {unknown} in --replace {spec!r}; known: none, {', '.join(FIELDS)}")
    return [i for n in names for i in FIELDS[n] if i < dim]


def hidden(obs: dict, parts: tuple[str, ...]) -> dict:
    """``obs`` with the sampled points of ``parts`` zeroed and flagged absent (a part out of view)."""
    if not parts:
        return obs
    obs = dict(obs, points=obs["points"].copy(), part_present=obs["part_present"].copy())
    n = len(obs["points"]) // len(OBJECT_PARTS)
    for name in parts:
        k = OBJECT_PARTS.index(PART_CLASSES.index(name))
        obs["points"][k * n:(k + 1) * n] = 0.0
        obs["part_present"][k] = 0.0
    return obs


def run_condition(path: str, spec: str, objects: tuple[str, ...], split: str, episodes: int, gt_masks: bool,
                  hide: tuple[str, ...] = ()) -> dict:
    cfg, policy = load_estimated_policy(path)
    if gt_masks:
        cfg = dataclasses.replace(cfg, obs="points-gt", segmenter="")
    env = make_env_for(cfg, split, objects=objects or None)
    estimate = policy.estimate
    idx = field_indices(spec, TASK_STATE_DIM[policy.version])

    def partly_true(obs):
        est = estimate(hidden(obs, hide)).copy()
        est[idx] = env.unwrapped.task_state(policy.version)[idx]
        return est

    policy.estimate = partly_true
    t0 = time.time()
    metrics = evaluate(policy, env, episodes, seed=0, per_episode=True)  # seeds 0 .. episodes-1
    out = dict(replace=spec, gt_masks=gt_masks, hide=list(hide), wall_s=round(time.time() - t0, 1), **metrics)
    tag = ("true masks, " if gt_masks else "") + ("hidden " + "+".join(hide) + ", " if hide else "")
    print(f"{tag}replace {spec}: success {out['success_rate']:.2f}, energy {out['energy']:.1f} ({out['wall_s']:.0f} s)",
          flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="an estimated-state policy file (csac-arm distill --predict state)")
    ap.add_argument("--object", action="append", default=None, metavar="FILE.json", help="custom object(s)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--episodes", type=int, default=20, help="seeds 0 .. episodes-1, as csac-arm evaluate")
    ap.add_argument("--replace", action="append", default=None,
                    help="fields replaced by their true values, comma-joined (repeat for several conditions)")
    ap.add_argument("--gt-masks", action="store_true", help="also run every condition on the true part masks")
    ap.add_argument("--hide", action="append", default=None, choices=[PART_CLASSES[i] for i in OBJECT_PARTS],
                    help="a part whose points the estimator does not see (repeat for several)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    for spec in args.replace or ["none"]:
        field_indices(spec, max(TASK_STATE_DIM.values()))  # a typo fails before the first episode, not after an hour
    objects = tuple(args.object or ())
    res = [run_condition(args.policy, s, objects, args.split, args.episodes, gt, tuple(args.hide or ()))
           for gt in ((False, True) if args.gt_masks else (False,)) for s in args.replace or ["none"]]
    if args.json:
        atomic_write_json(args.json, dict(policy=args.policy, objects=list(objects), split=args.split, conditions=res))


if __name__ == "__main__":
    main()
