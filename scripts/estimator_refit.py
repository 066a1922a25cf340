r"""Offline refits of a state-route estimator on a finished distill run's frames (issue 12).

Trains a fresh ``TaskStateEstimator`` on every frame of the run's iterations but the last
(its normalisation set from them), with a loss variant, and reports the target-estimate error
on the last iteration's new frames: the composite's own states on objects the fit never saw
(what the run's ``new_target_err_m`` measures), by the tool's distance to the target.

- ``base``: the distill loss (``estimate_loss``: every normalised output alike);
- ``near``: each frame weighted by 1 / max(tool-to-target distance, 5 cm), mean weight 1;
- ``target5``: the three target rows weighted 5x;
- ``votes``, ``votes-near``: the base and near losses for an estimator whose target point the
  handle's points vote for (``TaskStateEstimator(votes=True)``);
- ``drop``: the base loss with part dropout: in each training frame every part class but the
  target's is removed from the input with probability ``DROP_P`` (as if out of view), so that
  the estimate cannot lean on the front alone (hiding the panel takes the camera drawer on
  Playground's cabinet to 0 of 20: ``results/foreign/README.md``).

    .venv/bin/python scripts/estimator_refit.py \
        runs/distill/open-drawer-points-state-cmd-rgbd-e60-s0/checkpoint.pt near 3000 --seed 0

``--frames TRAIN.npz ...`` fits on frames of ``scripts/collect_frames.py`` instead, and reports the
error on each ``--test`` file (frames of other objects: held-out validation drawers, a foreign
cabinet), by distance, with ``--json`` to keep the figures:

    .venv/bin/python scripts/estimator_refit.py votes 3000 --frames train.npz --test val.npz cabinet.npz
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from csac_arm.common.io import atomic_write_json
from csac_arm.envs.objects import PART_ID
from csac_arm.perception.task_estimator import TaskStateEstimator, estimate_loss

VARIANTS = ("base", "near", "target5", "votes", "votes-near", "drop")
NEAR_FLOOR = 0.05  # m: closer frames weigh as much as one at 5 cm
DROP_P = 0.3


def load_frames(args) -> tuple[dict, np.ndarray, list[tuple[str, dict, np.ndarray]]]:
    """(training frames, their labels, [(name, test frames, labels)]) from a distill checkpoint
    (its last iteration's new frames are the test) or from ``--frames`` / ``--test`` files."""
    keys = ("obs", "points", "mask")
    if args.frames:
        tr = [np.load(name) for name in args.frames]
        tests = [(name, {k: f[k] for k in keys}, f["labels"]) for name, f in ((n, np.load(n)) for n in args.test)]
        return ({k: np.concatenate([f[k] for f in tr]) for k in keys}, np.concatenate([f["labels"] for f in tr]),
                tests)
    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    data, y = ck["data"], ck["labels"]
    cut = [h["samples"] for h in ck["history"]][-2]
    return ({k: v[:cut] for k, v in data.items()}, y[:cut],
            [("last iteration", {k: v[cut:] for k, v in data.items()}, y[cut:])])


def errors_by_distance(est: TaskStateEstimator, frames: dict, y: np.ndarray) -> dict:
    """Median target error (mm) by tool-to-target distance, and the 90th percentile within 15 cm."""
    with torch.no_grad():
        pr = est.predict(*(torch.as_tensor(frames[k]) for k in ("obs", "points", "mask"))).numpy()
    e = np.linalg.norm(pr[:, 0:3] - y[:, 0:3], axis=1)
    d = np.linalg.norm(y[:, 0:3], axis=1)
    bands = {"all": d >= 0, "<6cm": d < 0.06, "6-15": (d >= 0.06) & (d < 0.15), "15-30": (d >= 0.15) & (d < 0.3),
             ">30": d >= 0.3}
    out = {k: round(float(np.median(e[m])) * 1000, 1) if m.any() else None for k, m in bands.items()}
    near = d < 0.15
    out["p90 <15cm"] = round(float(np.percentile(e[near], 90)) * 1000, 1) if near.any() else None
    out["frames"] = int(len(y))
    return out


def drop_parts(points: torch.Tensor, mask: torch.Tensor, target_class: int, p: float, rng) -> torch.Tensor:
    """``mask`` with each non-target part class removed from each frame with probability ``p``."""
    classes = points.shape[-1] - 3
    drop = torch.as_tensor(rng.random((points.shape[0], classes)) < p)
    drop[:, target_class] = False
    onehot = points[..., 3:] > 0.5  # (B, N, C)
    gone = (onehot & drop[:, None, :]).any(-1)
    return mask * (~gone).to(mask.dtype)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("positional", nargs="+", metavar="[CHECKPOINT] VARIANT UPDATES",
                    help=f"a state-route distill run's checkpoint.pt (unless --frames), the variant {VARIANTS} and "
                         "the number of updates")
    ap.add_argument("--frames", nargs="+", default=None,
                    help="training frames (scripts/collect_frames.py; several files are joined) instead of a checkpoint")
    ap.add_argument("--test", nargs="*", default=[], help="with --frames: frame files to report the error on")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None)
    ap.add_argument("--reference", default=None, metavar="POLICY",
                    help="also report the errors of this estimated-state policy file's estimator on the --test frames")
    args = ap.parse_args()
    pos = args.positional
    if len(pos) not in (2, 3) or pos[-2] not in VARIANTS or not pos[-1].isdigit():
        raise SystemExit(f"usage: [CHECKPOINT] VARIANT UPDATES with VARIANT one of {VARIANTS}, got {pos}")
    args.checkpoint, args.variant, args.updates = (pos[0] if len(pos) == 3 else None), pos[-2], int(pos[-1])
    if (args.checkpoint is None) == (args.frames is None) or (args.frames and not args.test):
        raise SystemExit("give a distill checkpoint, or --frames TRAIN.npz with --test FILE.npz ...")
    torch.set_num_threads(1)
    train, y, tests = load_frames(args)
    cut = len(y)
    print("training frames", cut, flush=True)
    tr = {k: torch.as_tensor(v) for k, v in train.items()}
    ytr = torch.as_tensor(y)
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    est = TaskStateEstimator(tr["obs"].shape[1], tr["points"].shape[2], PART_ID["handle"],
                             votes=args.variant.startswith("votes"), out_dim=y.shape[1])
    est.set_normalisation(train["obs"], train["points"], train["mask"], y)
    opt = torch.optim.Adam(est.parameters(), lr=1e-3)
    row_w = torch.ones(y.shape[1])
    row_w[0:3] = 5.0
    t0 = time.time()
    for _ in range(args.updates):
        idx = torch.as_tensor(rng.integers(0, cut, size=64))
        o, p, m, t = tr["obs"][idx], tr["points"][idx], tr["mask"][idx], ytr[idx]
        if args.variant == "drop":
            m = drop_parts(p, m, est.target_class, DROP_P, rng)
        if args.variant != "target5":  # near: the distill option --near-floor 0.05
            loss = estimate_loss(est, o, p, m, t, NEAR_FLOOR if args.variant.endswith("near") else None)
        else:  # target5: the same squared errors, the target rows weighted
            err = (est(o, p, m) - est.normalised_target(t, p, m)).pow(2)
            loss = (err * row_w).mean() / row_w.mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    est.eval()
    results = {name: errors_by_distance(est, frames, labels) for name, frames, labels in tests}
    if args.reference:
        from csac_arm.rl.estimate import estimator_from_state, read_estimated_policy_file

        ref = estimator_from_state(read_estimated_policy_file(args.reference)["estimator"])
        reference = {name: errors_by_distance(ref, frames, labels) for name, frames, labels in tests}
        for name, r in reference.items():
            print("reference", args.reference, name, "target err mm:", r, flush=True)
    for name, r in results.items():
        print(args.variant, args.updates, "seed", args.seed, f"{time.time() - t0:.0f}s", name, "target err mm:", r,
              flush=True)
    if args.json:
        atomic_write_json(args.json, dict(variant=args.variant, updates=args.updates, seed=args.seed,
                                          train=args.frames or [args.checkpoint], training_frames=cut, test=results,
                                          **({"reference": dict(policy=args.reference, test=reference)}
                                             if args.reference else {})))


if __name__ == "__main__":
    main()
