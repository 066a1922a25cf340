r"""Where an estimated-state camera policy's estimate is wrong, in closed loop (issue 12).

Runs a ``csac-arm distill --predict state`` policy file on its validation objects (the run's
``val_split``, seeds from 50020: never the test ids) and records at every step, before the
action is taken, the distance from the tool to the target point and the error of the
camera's target estimate (both from the simulator: a diagnostic, not a policy's input).
Per episode: success, final progress, the closest approach, the median estimate error in
bands of tool distance, and the object's handle type; then success by handle type and the
median error by band over the successes and over the failures.

    .venv/bin/python scripts/estimate_errors.py src/csac_arm/rl/policies/open-drawer-points.pt --episodes 30 \
        --json results/distill/estimate-errors/open-drawer-points.json
"""

from __future__ import annotations

import argparse
from collections import defaultdict

import numpy as np

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.estimate import load_estimated_policy
from csac_arm.rl.rollout import run_episode

FIRST_SEED = 50020  # the fresh validation seeds of results/distill (val100 files)
BANDS = ((0.30, np.inf), (0.15, 0.30), (0.06, 0.15), (0.0, 0.06))
"""Tool-to-target distance bands (m), far to near."""


def band_medians(dist: np.ndarray, err: np.ndarray) -> list[float | None]:
    """Median of ``err`` over the steps whose ``dist`` lies in each band (None: no such step)."""
    out = []
    for lo, hi in BANDS:
        m = (dist >= lo) & (dist < hi)
        out.append(float(np.median(err[m])) if m.any() else None)
    return out


def run(path: str, episodes: int) -> dict:
    cfg, policy = load_estimated_policy(path)
    env = make_env_for(cfg, cfg.val_split)
    act = policy.act
    rows = []
    for ep in range(episodes):
        dist, err = [], []

        def traced(obs, dist=dist, err=err):
            a = act(obs)  # sets policy.last_estimate from this frame
            b = env.unwrapped
            target = b.target_point()
            dist.append(float(np.linalg.norm(b.data.site_xpos[b.scene.tcp_site] - target)))
            err.append(float(np.linalg.norm(policy.last_estimate[:3] - target)))
            return a

        policy.act = traced
        st = run_episode(env, policy, seed=FIRST_SEED + ep)
        b = env.unwrapped
        d, e = np.array(dist), np.array(err)
        rows.append(dict(seed=FIRST_SEED + ep, object=st.object, success=bool(st.success), steps=len(d),
                         progress=st.progress, closest_m=float(d.min()),
                         error_by_band_m=band_medians(d, e), handle_type=b.scene.obj.params.get("handle_type")))
        print(rows[-1], flush=True)
    by_type = defaultdict(list)
    for r in rows:
        by_type[str(r["handle_type"])].append(r["success"])

    def pooled(succ: bool) -> list[float | None]:
        cols = np.array([[np.nan if x is None else x for x in r["error_by_band_m"]] for r in rows
                         if r["success"] == succ], float).reshape(-1, len(BANDS))
        return [None if np.isnan(c).all() else float(np.nanmedian(c)) for c in cols.T]

    return dict(policy=path, split=cfg.val_split, first_seed=FIRST_SEED, episodes=episodes,
                bands_m=[[lo, None if np.isinf(hi) else hi] for lo, hi in BANDS],
                success_rate=float(np.mean([r["success"] for r in rows])),
                success_by_handle_type={k: dict(episodes=len(v), success_rate=float(np.mean(v)))
                                        for k, v in sorted(by_type.items())},
                error_by_band_successes_m=pooled(True), error_by_band_failures_m=pooled(False), rows=rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="an estimated-state policy file (csac-arm distill --predict state)")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    res = run(args.policy, args.episodes)
    print({k: v for k, v in res.items() if k != "rows"})
    if args.json:
        atomic_write_json(args.json, res)


if __name__ == "__main__":
    main()
