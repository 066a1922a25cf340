"""How far a policy's energy is above the floor of its own motion (issue 10, the valve).

The env's energy is the sum over control steps of the mean ||qdot||^2 over the substeps
(arm joints). By Cauchy-Schwarz, moving the arm from q_start to q_end in T control steps
of dt seconds costs at least ||q_end - q_start||^2 / (T dt^2): constant speed along the
straight joint-space line. So at a given number of steps, a policy can save energy only
by a shorter or more even motion; below that floor it must take more steps. For each
episode this prints the energy E, the steps T, the joint path length L, the straight
line's length, the floor at T, and the steps the floor would need to reach a target energy.

    .venv/bin/python scripts/energy_floor.py runs/.../best.pt --episodes 20 --target 28.1
"""

from __future__ import annotations

import argparse

import numpy as np

from csac_arm.common.io import atomic_write_json
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.config import VALIDATION_SEED
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.rollout import AgentPolicy, run_episode


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("checkpoint")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--split", default="sample", help="'sample' with the validation seeds (default), or 'test'")
    ap.add_argument("--target", type=float, default=None, help="an energy to reach: the steps its floor needs")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    cfg, agent = load_agent(args.checkpoint)
    env = make_env_for(cfg, args.split)
    u = env.unwrapped
    seed0 = VALIDATION_SEED if args.split == "sample" else 0
    qs: list[np.ndarray] = []
    arm = lambda: u.data.qpos[u.scene.arm_qpos].copy()  # noqa: E731

    class Recorded(AgentPolicy):  # the arm's configuration at reset, then after every step
        def reset(self, env) -> None:
            super().reset(env)
            qs[:] = [arm()]

    rows = []
    for k in range(args.episodes):
        ep = run_episode(env, Recorded(agent, None, True), seed=seed0 + k, on_step=lambda *_: qs.append(arm()))
        if not ep.success:
            continue
        path, t = np.array(qs), ep.steps
        dt = u.cfg.substeps * u.scene.model.opt.timestep  # the control period (the scene exists after reset)
        length = float(np.linalg.norm(np.diff(path, axis=0), axis=1).sum())
        line = float(np.linalg.norm(path[-1] - path[0]))
        floor = line ** 2 / (t * dt ** 2)
        row = dict(energy=ep.energy, steps=t, path_length=length, line_length=line, floor_at_steps=floor,
                   floor_fraction=floor / ep.energy)
        if args.target:
            row["steps_for_target"] = line ** 2 / (args.target * dt ** 2)
        rows.append(row)
    keys = list(rows[0]) if rows else []
    summary = {k: float(np.median([r[k] for r in rows])) for k in keys}
    print(f"{args.checkpoint}: {len(rows)} successful of {args.episodes} episodes; medians:")
    for k, v in summary.items():
        print(f"  {k:18s} {v:8.3f}")
    if args.json:
        atomic_write_json(args.json, dict(checkpoint=args.checkpoint, split=args.split, median=summary, episodes=rows))


if __name__ == "__main__":
    main()
