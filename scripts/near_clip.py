r"""An estimated-state policy file with its estimator's target offset clipped near the handle
(``TaskStateEstimator.near_clip``): where the estimated target lies within ``--distance`` of
the tool and the target part is in view, the learned offset from the part's sampled centroid
is shortened to at most ``--radius``. The weights are unchanged; the rule is saved in the file
(and in its ONNX graph). ``results/distill/README.md``, "The offset clipped near the handle".

    .venv/bin/python scripts/near_clip.py src/csac_arm/rl/policies/open-drawer-points.pt \
        runs/near-clip/open-drawer-points-d15-r2.pt --distance 0.15 --radius 0.02
"""

from __future__ import annotations

import argparse
from pathlib import Path

from csac_arm.perception.task_estimator import checked_near_clip
from csac_arm.rl.checkpoint import save_checkpoint
from csac_arm.rl.estimate import read_estimated_policy_file


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="an estimated-state policy file (csac-arm distill --predict state)")
    ap.add_argument("out")
    ap.add_argument("--distance", type=float, required=True, help="m: clip where the estimated target is this near")
    ap.add_argument("--radius", type=float, required=True, help="m: the longest offset from the centroid kept there")
    args = ap.parse_args()
    state = read_estimated_policy_file(args.policy)
    state["estimator"]["near_clip"] = checked_near_clip((args.distance, args.radius))  # the estimator's own check
    state["provenance"] = {**state.get("provenance", {}), "near_clip": dict(
        source=args.policy, distance=args.distance, radius=args.radius)}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(Path(args.out), state)
    print(f"{args.out}: {args.policy} with near_clip ({args.distance}, {args.radius})")


if __name__ == "__main__":
    main()
