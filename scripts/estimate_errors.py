r"""Where an estimated-state camera policy's estimate is wrong, in closed loop (issue 12).

Runs a ``csac-arm distill --predict state`` policy file on its validation objects (the run's
``val_split``, seeds from 50020: never the test ids) and records at every step, before the
action is taken, the distance from the tool to the target point and the error of the
camera's target estimate (both from the simulator: a diagnostic, not a policy's input).
Per episode: success, final progress, the closest approach, the median estimate error in
bands of tool distance, and the object's handle type; then success by handle type and the
median error by band over the successes and over the failures. ``--trace FILE.npz`` also
keeps every step's true target, estimated target and tool position (world frame, m) and the
task's progress, per episode; ``--analyse-trace FILE.npz`` reads one and splits each
episode's error on the near approach (tool within 15 cm, the handle not yet moving) into a
bias (the mean error vector) and a spread about it, beside what a causal running mean of the
world-frame estimates would have had (whether filtering over frames could help), and the
bias along the way the part moved, sideways and up.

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


def run(path: str, episodes: int, trace: dict | None = None) -> dict:
    cfg, policy = load_estimated_policy(path)
    env = make_env_for(cfg, cfg.val_split)
    act = policy.act
    rows = []
    for ep in range(episodes):
        dist, err, steps = [], [], []

        def traced(obs, dist=dist, err=err, steps=steps):
            a = act(obs)  # sets policy.last_estimate from this frame
            b = env.unwrapped
            target, tcp = b.target_point(), b.data.site_xpos[b.scene.tcp_site]
            dist.append(float(np.linalg.norm(tcp - target)))
            err.append(float(np.linalg.norm(policy.last_estimate[:3] - target)))
            steps.append(np.concatenate([target, policy.last_estimate[:3], tcp, [b.evaluate()["progress"]]]))
            return a

        policy.act = traced
        st = run_episode(env, policy, seed=FIRST_SEED + ep)
        b = env.unwrapped
        d, e = np.array(dist), np.array(err)
        rows.append(dict(seed=FIRST_SEED + ep, object=st.object, success=bool(st.success), steps=len(d),
                         progress=st.progress, closest_m=float(d.min()),
                         error_by_band_m=band_medians(d, e), handle_type=b.scene.obj.params.get("handle_type")))
        print(rows[-1], flush=True)
        if trace is not None:  # per step: true target, estimated target, tool (world, m), progress
            trace[f"s{FIRST_SEED + ep}_{'ok' if st.success else 'fail'}"] = np.array(steps, np.float32)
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


def time_structure(steps: np.ndarray) -> dict | None:
    """One traced episode (rows: true target, estimated target, tool, progress): on the near
    approach, the median error (m) of the raw estimate and of a causal running mean of the
    world-frame estimates (uniform, and weighted by 1 / max(distance, 5 cm)^2), the bias (norm
    of the mean error vector) and the spread (rms about it). None: no near-approach step."""
    tgt, est, tcp = steps[:, 0:3], steps[:, 3:6], steps[:, 6:9]
    d, e = np.linalg.norm(tcp - tgt, axis=1), est - tgt
    moved = np.linalg.norm(np.diff(tgt, axis=0), axis=1) > 1e-4
    start = int(np.argmax(moved)) if moved.any() else len(steps)  # the first step the part moves
    near = (np.arange(len(steps)) < start) & (d < 0.15)
    if not near.any():
        return None
    out = dict(steps=int(near.sum()), raw_m=float(np.median(np.linalg.norm(e[near], axis=1))))
    for name, p in (("running_mean_m", 0), ("running_mean_near_m", 2)):
        w = 1.0 / np.maximum(d, 0.05) ** p
        f = np.cumsum(w[:, None] * est, 0) / np.cumsum(w)[:, None]
        out[name] = float(np.median(np.linalg.norm(f[near] - tgt[near], axis=1)))
    bias = e[near].mean(0)
    out.update(bias_m=float(np.linalg.norm(bias)), spread_m=float(np.sqrt(((e[near] - bias) ** 2).sum(1).mean())))
    ax = tgt[-1] - tgt[min(start, len(steps) - 1)]  # the bias along the way the part moved (a drawer's pull),
    if np.linalg.norm(ax) > 1e-3:  # sideways and up
        ax /= np.linalg.norm(ax)
        lat = np.cross([0.0, 0.0, 1.0], ax)
        lat /= max(np.linalg.norm(lat), 1e-8)
        out["bias_axis_lateral_up_m"] = [float(bias @ ax), float(bias @ lat), float(bias[2])]
    return out


def analyse_trace(path: str) -> dict:
    """``time_structure`` of every episode of a ``--trace`` file, and the medians over episodes."""
    z = np.load(path)
    per = {k: r for k in z.files if (r := time_structure(z[k])) is not None}
    keys = ("raw_m", "running_mean_m", "running_mean_near_m", "bias_m", "spread_m")
    comps = np.array([r["bias_axis_lateral_up_m"] for r in per.values() if "bias_axis_lateral_up_m" in r]).reshape(-1, 3)
    return dict(trace=path, episodes=per, median_over_episodes={k: float(np.median([r[k] for r in per.values()]))
                                                                for k in keys},
                bias_axis_lateral_up=dict(episodes=len(comps), median_abs_m=np.median(np.abs(comps), 0).tolist(),
                                          mean_m=comps.mean(0).tolist()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", nargs="?", help="an estimated-state policy file (csac-arm distill --predict state)")
    ap.add_argument("--episodes", type=int, default=30)
    ap.add_argument("--json", default=None)
    ap.add_argument("--trace", default=None, help="an .npz of every step's true and estimated target, tool, progress")
    ap.add_argument("--analyse-trace", default=None, help="a --trace .npz to analyse instead of running a policy")
    args = ap.parse_args()
    if args.analyse_trace:
        res = analyse_trace(args.analyse_trace)
        print(res["median_over_episodes"], res["bias_axis_lateral_up"])
        if args.json:
            atomic_write_json(args.json, res)
        return
    if not args.policy:
        ap.error("give a policy file (or --analyse-trace)")
    trace = {} if args.trace else None
    res = run(args.policy, args.episodes, trace)
    if args.trace:
        np.savez_compressed(args.trace, **trace)
    print({k: v for k, v in res.items() if k != "rows"})
    if args.json:
        atomic_write_json(args.json, res)


if __name__ == "__main__":
    main()
