r"""Offline refits of a state-route estimator on a finished distill run's frames (issue 12).

Trains a fresh ``TaskStateEstimator`` on every frame of the run's iterations but the last
(its normalisation set from them), with a loss variant, and reports the target-estimate error
on the last iteration's new frames: the composite's own states on objects the fit never saw
(what the run's ``new_target_err_m`` measures), by the tool's distance to the target.

- ``base``: the distill loss (``estimate_loss``: every normalised output alike);
- ``near``: each frame weighted by 1 / max(tool-to-target distance, 5 cm), mean weight 1;
- ``target5``: the three target rows weighted 5x.

    .venv/bin/python scripts/estimator_refit.py \
        runs/distill/open-drawer-points-state-cmd-rgbd-e60-s0/checkpoint.pt near 3000 --seed 0
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import torch

from csac_arm.envs.objects import PART_ID
from csac_arm.perception.task_estimator import TaskStateEstimator, estimate_loss

VARIANTS = ("base", "near", "target5")
NEAR_FLOOR = 0.05  # m: closer frames weigh as much as one at 5 cm


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("checkpoint", help="a state-route distill run's checkpoint.pt")
    ap.add_argument("variant", choices=VARIANTS)
    ap.add_argument("updates", type=int)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    torch.set_num_threads(1)
    ck = torch.load(args.checkpoint, map_location="cpu", weights_only=False)
    data, y = ck["data"], ck["labels"]
    cut = [h["samples"] for h in ck["history"]][-2]
    print("frames", len(y), "train", cut, flush=True)
    tr = {k: torch.as_tensor(v[:cut]) for k, v in data.items()}
    te = {k: torch.as_tensor(v[cut:]) for k, v in data.items()}
    ytr = torch.as_tensor(y[:cut])
    torch.manual_seed(args.seed)
    rng = np.random.default_rng(args.seed)
    est = TaskStateEstimator(tr["obs"].shape[1], tr["points"].shape[2], PART_ID["handle"])
    est.set_normalisation(data["obs"][:cut], data["points"][:cut], data["mask"][:cut], y[:cut])
    opt = torch.optim.Adam(est.parameters(), lr=1e-3)
    row_w = torch.ones(18)
    row_w[0:3] = 5.0
    t0 = time.time()
    for _ in range(args.updates):
        idx = torch.as_tensor(rng.integers(0, cut, size=64))
        o, p, m, t = tr["obs"][idx], tr["points"][idx], tr["mask"][idx], ytr[idx]
        if args.variant in ("base", "near"):  # near: the distill option --near-floor 0.05
            loss = estimate_loss(est, o, p, m, t, NEAR_FLOOR if args.variant == "near" else None)
        else:  # target5: the same squared errors, the target rows weighted
            err = (est(o, p, m) - est.normalised_target(t, p, m)).pow(2)
            loss = (err * row_w).mean() / row_w.mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    est.eval()
    with torch.no_grad():
        pr = est.predict(te["obs"], te["points"], te["mask"]).numpy()
    e = np.linalg.norm(pr[:, 0:3] - y[cut:, 0:3], axis=1)
    d = np.linalg.norm(y[cut:, 0:3], axis=1)

    def med(mask):
        return round(float(np.median(e[mask])) * 1000, 1)

    print(args.variant, args.updates, "seed", args.seed, f"{time.time() - t0:.0f}s", "test target err mm: all",
          med(d >= 0), "<6cm", med(d < 0.06), "6-15", med((d >= 0.06) & (d < 0.15)), "15-30",
          med((d >= 0.15) & (d < 0.3)), ">30", med(d >= 0.3), "| p90 <15cm",
          round(float(np.percentile(e[d < 0.15], 90)) * 1000, 1), flush=True)


if __name__ == "__main__":
    main()
