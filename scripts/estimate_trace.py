r"""How an estimated-state camera policy's target-point error behaves over an episode (issue 14).

Runs an estimated-state policy (``csac-arm distill --predict state``) and, at every step, puts
the camera's target-point estimate beside the simulator's (a diagnostic: the truth is no
policy's input). Prints the median error by tool-to-target distance for successful and failed
episodes, its components in the true grasp frame within 15 cm of the handle, and what a
fading-memory average of the world-frame estimates (``--ema``) would have read instead: if the
error were frame-to-frame noise, averaging would shrink it; if it is a bias that persists over
an episode, it does not.

    .venv/bin/python scripts/estimate_trace.py src/csac_arm/rl/policies/open-drawer-points.pt \
        --object examples/foreign/playground_cabinet.json --episodes 20 --json trace.json
"""

from __future__ import annotations

import argparse

import mujoco
import numpy as np

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.estimate import load_estimated_policy
from csac_arm.rl.rollout import run_episode

BINS = (0.0, 0.05, 0.10, 0.15, 0.25, 0.40, 2.0)
"""Tool-to-target distance bins (m)."""
NEAR = 0.15
"""Within this distance (m) the error is also split along the grasp frame's axes."""


def trace(path: str, split: str, objects: tuple[str, ...], episodes: int) -> list[dict]:
    """Per episode (seeds 0 .. episodes-1): success and, per step, the estimated and true
    target points and the tool's position (world frame) and the true grasp frame."""
    cfg, policy = load_estimated_policy(path)
    env = make_env_for(cfg, split, objects=objects or None)
    steps: list[dict] = []
    estimate = policy.estimate

    def traced(obs):
        est = estimate(obs)
        u = env.unwrapped
        true = u.task_state(policy.version)
        steps.append(dict(est=est[:3].tolist(), true=true[:3].tolist(), quat=true[3:7].tolist(),
                          tcp=u.data.site_xpos[u.scene.tcp_site].tolist()))
        return est

    policy.estimate = traced
    out = []
    for seed in range(episodes):
        steps = []
        ep = run_episode(env, policy, seed=seed)
        out.append(dict(seed=seed, success=bool(ep.success), steps=steps))
        print(f"episode {seed}: {'success' if ep.success else 'failure'}, {len(steps)} steps", flush=True)
    return out


def smoothed(steps: list[dict], w: float) -> np.ndarray:
    """Fading-memory average of the world-frame target estimates (w = 0: the estimate itself)."""
    acc, norm, out = np.zeros(3), 0.0, []
    for s in steps:
        acc, norm = acc * w + np.asarray(s["est"]), norm * w + 1.0
        out.append(acc / norm)
    return np.asarray(out)


def error_table(episodes: list[dict], w: float) -> dict:
    """Median target error (cm) and step count per distance bin, for successes and failures."""
    table = {}
    for outcome in ("success", "failure"):
        errs: list[list[float]] = [[] for _ in BINS[:-1]]
        for ep in episodes:
            if ep["success"] != (outcome == "success"):
                continue
            est = smoothed(ep["steps"], w)
            for s, e in zip(ep["steps"], est):
                true, tcp = np.asarray(s["true"]), np.asarray(s["tcp"])
                k = int(np.searchsorted(BINS, np.linalg.norm(true - tcp), side="right")) - 1
                errs[min(k, len(errs) - 1)].append(float(np.linalg.norm(e - true)) * 100)
        table[outcome] = [dict(lo=BINS[k], hi=BINS[k + 1], n=len(v), median_cm=round(float(np.median(v)), 2) if v else None)
                          for k, v in enumerate(errs)]
    return table


def near_components(episodes: list[dict]) -> dict:
    """Within NEAR of the handle: median |error| and mean error (cm) along the true grasp frame's x, y, z."""
    out = {}
    for outcome in ("success", "failure"):
        comp = []
        for ep in episodes:
            if ep["success"] != (outcome == "success"):
                continue
            for s in ep["steps"]:
                true, tcp = np.asarray(s["true"]), np.asarray(s["tcp"])
                if np.linalg.norm(true - tcp) < NEAR:
                    mat = np.empty(9)
                    mujoco.mju_quat2Mat(mat, np.asarray(s["quat"], np.float64))
                    comp.append(mat.reshape(3, 3).T @ (np.asarray(s["est"]) - true) * 100)
        c = np.asarray(comp).reshape(-1, 3)
        out[outcome] = dict(n=len(c), median_abs_cm=np.median(np.abs(c), 0).round(2).tolist() if len(c) else None,
                            mean_cm=c.mean(0).round(2).tolist() if len(c) else None)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("policy", help="an estimated-state policy file (csac-arm distill --predict state)")
    ap.add_argument("--object", action="append", default=None, metavar="FILE.json", help="custom object(s)")
    ap.add_argument("--split", default="test")
    ap.add_argument("--episodes", type=int, default=20, help="seeds 0 .. episodes-1, as csac-arm evaluate")
    ap.add_argument("--ema", type=float, nargs="*", default=[0.5, 0.8, 0.9],
                    help="weights of past estimates in the fading-memory averages compared")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    if any(not 0 <= w < 1 for w in args.ema):
        raise SystemExit(f"--ema weights must lie in [0, 1), got {args.ema}")
    episodes = trace(args.policy, args.split, tuple(args.object or ()), args.episodes)
    tables = {str(w): error_table(episodes, w) for w in [0.0, *args.ema]}
    for w, table in tables.items():
        print(f"{'estimate' if w == '0.0' else 'average, w = ' + w}:")
        for outcome, rows in table.items():
            cells = "  ".join(f"{r['lo']:.2f}-{r['hi']:.2f} m: {r['median_cm']} cm (n {r['n']})" for r in rows if r["n"])
            print(f"  {outcome}: {cells}")
    comps = near_components(episodes)
    for outcome, c in comps.items():
        print(f"within {NEAR} m, {outcome}: median |error| along grasp x, y, z {c['median_abs_cm']} cm, mean {c['mean_cm']} cm"
              f" (n {c['n']})")
    if args.json:
        atomic_write_json(args.json, dict(policy=args.policy, objects=list(args.object or ()), split=args.split,
                                          episodes=args.episodes, success=sum(e["success"] for e in episodes),
                                          error_by_distance=tables, near_components=comps))


if __name__ == "__main__":
    main()
