r"""``csac-arm evaluate`` of an estimated-state policy file under a variant of its near rule
(issue 14's cabinet; ``results/distill/README.md``, "Other near rules").

The shipped rule (``TaskStateEstimator.near_clip`` (d, r)) shortens the target's learned offset
from the handle points' centroid to at most r where the *estimated* target lies within d of
the tool. Two variants, applied at estimation time with the weights unchanged:

- ``--trigger centroid`` (or ``either``): the rule acts where the handle points' *centroid*
  lies within d (or either does): a far-off estimate is then clipped too;
- ``--snap D``: where the estimated target lies within D of the tool (``inf``: everywhere) and
  the handle's sampled points are elongated (eigenvalue ratio above ``--snap-ratio``, at least
  5 points), the grasp frame's bar axis (its y column) is replaced by the points' principal
  axis, and its x column re-orthogonalised to it (the grasp frame is the rest of what the
  cabinet's failures get wrong).

Everything after ``--`` goes to ``csac-arm evaluate``:

    .venv/bin/python scripts/near_rules.py --trigger centroid --distance 0.15 -- --threads 1 evaluate \
        src/csac_arm/rl/policies/open-drawer-points.pt --object examples/foreign/playground_cabinet.json \
        --episodes 20 --split test --json out.json
"""

from __future__ import annotations

import argparse
import sys

import torch

from csac_arm.perception import task_estimator as te

TRIGGERS = ("estimate", "centroid", "either")


def patched(trigger: str, distance: float | None, snap: float | None, ratio: float):
    """``TaskStateEstimator.estimate`` with the chosen near rule."""

    def estimate(self, flat, points, mask):
        est, c = self.unclipped_estimate(flat, points, mask)
        if self.near_clip is None:
            return est
        d = distance if distance is not None else self.near_clip[0]
        r = self.near_clip[1]
        w = points[..., 3 + self.target_class].float() * mask.float()
        seen = w.sum(1, keepdim=True) > 0
        est_near = est[:, 0:3].norm(dim=1, keepdim=True) < d
        cen_near = c.norm(dim=1, keepdim=True) < d
        near = seen & {"estimate": est_near, "centroid": cen_near, "either": est_near | cen_near}[trigger]
        target = torch.where(near, te.shortened_offset(est[:, 0:3], c, r), est[:, 0:3])
        x, y = est[:, 3:6], est[:, 6:9]
        if snap is not None:
            n = w.sum(1, keepdim=True)
            q = points[..., :3].float() - c[:, None]
            cov = torch.einsum("bn,bni,bnj->bij", w, q, q) / n.clamp_min(1.0)[..., None]
            evals, evecs = torch.linalg.eigh(cov.double() + 1e-9 * torch.eye(3, dtype=torch.float64))
            b = evecs[..., -1].float()  # the principal axis,
            b = b * torch.sign((b * y).sum(1, keepdim=True) + 1e-12)  # signed like the estimate's bar axis
            long = (evals[:, -1] / evals[:, -2].clamp_min(1e-12)).float()[:, None] > ratio
            where = (n >= 5) & long & (target.norm(dim=1, keepdim=True) < snap)
            xn = x - (x * b).sum(1, keepdim=True) * b
            xn = xn / xn.norm(dim=1, keepdim=True).clamp_min(1e-8) * x.norm(dim=1, keepdim=True)
            x, y = torch.where(where, xn, x), torch.where(where, b * y.norm(dim=1, keepdim=True), y)
        return torch.cat([target, x, y, est[:, 9:]], dim=-1)

    return estimate


def main() -> None:
    argv = sys.argv[1:]
    if "--" not in argv:
        raise SystemExit("usage: near_rules.py [--trigger T] [--distance D] [--snap D] -- <csac-arm arguments>")
    cut = argv.index("--")
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--trigger", choices=TRIGGERS, default="estimate")
    ap.add_argument("--distance", type=float, default=None, help="m: the rule's d (default the file's)")
    ap.add_argument("--snap", type=float, default=None, help="m: snap the grasp frame's bar axis within this (inf: everywhere)")
    ap.add_argument("--snap-ratio", type=float, default=4.0)
    args = ap.parse_args(argv[:cut])
    if args.distance is not None and args.distance <= 0:
        raise SystemExit(f"--distance must be > 0 m, got {args.distance}")
    te.TaskStateEstimator.estimate = patched(args.trigger, args.distance, args.snap, args.snap_ratio)
    from csac_arm.cli import main as cli

    sys.argv = ["csac-arm", *argv[cut + 1:]]
    raise SystemExit(cli())


if __name__ == "__main__":
    main()
