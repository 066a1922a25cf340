"""Does a camera student see what its teacher acts on? (issue 12, the drawer student)

`collect` runs the state teacher (a shipped policy, noise 0.1 on its actions) on training
objects with the student's observation alongside ('points-gt': true masks, FCUW sampler)
and saves, per step, the student's flat observation, its part points, the teacher's task
state and the teacher's mean action (the distillation's label). `fit` regresses the label
from several inputs on the first 80 % of the episodes and reports the squared error on
the last 20 % (held out by episode): proprioception alone, with pieces of the privileged
task state, with the handle points' centroid, and the student's PointNet on the points.
A small gap between the PointNet row and the full-state row says the camera holds what the
teacher reads; a student that still fails then fails for another reason (its data, its
fit, compounding error).

    .venv/bin/python scripts/student_information.py collect --task open-drawer --episodes 120 --out /tmp/drawer.npz
    .venv/bin/python scripts/student_information.py fit /tmp/drawer.npz [--pointnet-steps 3000]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: see csac_arm/__init__.py

import argparse  # noqa: E402
import time
from dataclasses import replace

import numpy as np
import torch
from torch import nn

from csac_arm.common.seeding import seed_everything
from csac_arm.envs import make_env
from csac_arm.perception.pointnet import PointNet
from csac_arm.rl.buffer import ObsAdapter
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.env_factory import make_env_for
from csac_arm.rl.export import POLICIES_DIR
from csac_arm.rl.networks import mlp
from csac_arm.rl.rollout import to_env_action

# Columns of the task state (envs/observe.py task_state, obs version 2)
TASK_QUAT, TASK_PROGRESS, TASK_REL = slice(3, 7), slice(14, 15), slice(16, 19)


def collect(task: str, episodes: int, out: str, seed: int = 0, noise: float = 0.1) -> None:
    tcfg, teacher = load_agent(str(POLICIES_DIR / f"{task}.pt"))
    if tcfg.obs_version < 2:
        raise ValueError(f"the {task} teacher reads obs version {tcfg.obs_version}; this script needs version 2")
    env = make_env_for(replace(tcfg, obs="points-gt", agent=replace(tcfg.agent, encoder="auto")), "train")
    adapt = ObsAdapter(env.observation_space)
    tadapt = ObsAdapter(make_env(task, obs_mode="state", obs_version=tcfg.obs_version).observation_space)
    seed_everything(seed)
    rng = np.random.default_rng(seed)
    rec = {k: [] for k in ("obs", "points", "mask", "task", "label", "episode")}
    succ, t0 = [], time.time()
    for ep in range(episodes):
        o, _ = env.reset(seed=int(rng.integers(2**31)))
        base, low, high = env.unwrapped, env.action_space.low, env.action_space.high
        done, info = False, {}
        while not done:
            st = base.state_observation(tcfg.obs_version)
            label = to_env_action(teacher.act(tadapt(st)[0], deterministic=True), low, high).astype(np.float32)
            for k, v in zip(("obs", "points", "mask"), adapt(o)):
                rec[k].append(v)
            rec["task"].append(st["task"])
            rec["label"].append(label)
            rec["episode"].append(ep)
            a = np.clip(label + noise * rng.normal(size=label.shape), -1, 1).astype(np.float32)
            o, _, term, trunc, info = env.step(a)
            done = term or trunc
        succ.append(bool(info.get("success", False)))
    np.savez_compressed(out, success=np.array(succ), **{k: np.stack(v) for k, v in rec.items()})
    print(f"{task}: {episodes} episodes, {len(rec['label'])} steps, teacher success {np.mean(succ):.2f}, "
          f"{time.time() - t0:.0f} s -> {out}")


def _fit(inputs, y, train, steps, batch, encoder=None) -> tuple[float, float]:
    """Adam on the squared error of tanh(output) against the label; (train, held-out) MSE."""
    x, pts, mask = inputs
    mu, sd = x[train].mean(0), x[train].std(0) + 1e-6
    x = (x - mu) / sd
    head = nn.Sequential(mlp(x.shape[1] + (encoder.feature_dim if encoder else 0)), nn.Linear(256, y.shape[1]))
    params = list(head.parameters()) + (list(encoder.parameters()) if encoder else [])
    opt = torch.optim.Adam(params, lr=1e-3)

    def f(i):
        return torch.tanh(head(torch.cat([encoder(pts[i], mask[i]), x[i]], 1) if encoder else x[i]))

    idx_train, g = torch.as_tensor(np.flatnonzero(train)), np.random.default_rng(0)
    for _ in range(steps):
        i = idx_train[g.integers(0, len(idx_train), size=batch)]
        loss = (f(i) - y[i]).pow(2).mean()
        opt.zero_grad()
        loss.backward()
        opt.step()
    with torch.no_grad():
        err = torch.cat([(f(i) - y[i]).pow(2).mean(1) for i in torch.arange(len(y)).split(512)])
    return float(err[train].mean()), float(err[~train].mean())


def fit(path: str, mlp_steps: int = 4000, pointnet_steps: int = 3000) -> None:
    torch.manual_seed(0)
    d = np.load(path)
    ep = d["episode"]
    train = torch.as_tensor(ep < int(0.8 * (ep.max() + 1)))
    obs, tk, y = (torch.as_tensor(d[k]) for k in ("obs", "task", "label"))
    pts, mask = torch.as_tensor(d["points"]), torch.as_tensor(d["mask"])
    handle = ((pts[..., 3:].argmax(-1) == 0) & (mask > 0.5)).float()  # class 0: 'handle'
    centroid = (pts[..., :3] * handle[..., None]).sum(1) / handle.sum(1, keepdim=True).clamp_min(1)
    rows = {
        "proprioception": [obs],
        "+ task state (the teacher's observation)": [obs, tk],
        "+ target - tool": [obs, tk[:, TASK_REL]],
        "+ target - tool, part quaternion": [obs, tk[:, TASK_REL], tk[:, TASK_QUAT]],
        "+ target - tool, part quaternion, progress": [obs, tk[:, TASK_REL], tk[:, TASK_QUAT], tk[:, TASK_PROGRESS]],
        "+ handle points' centroid (tool frame)": [obs, centroid],
        "+ handle points' centroid, progress": [obs, centroid, tk[:, TASK_PROGRESS]],
    }
    print(f"{path}: {int(train.sum())} fitted / {int((~train).sum())} held-out steps; "
          f"held-out label variance {float(y[~train].var(0).mean()):.4f}")
    print("| input | fitted MSE | held-out MSE |\n|---|---|---|")
    for name, parts in rows.items():
        a, b = _fit((torch.cat(parts, 1), None, None), y, train, mlp_steps, 256)
        print(f"| {name} | {a:.4f} | {b:.4f} |", flush=True)
    if pointnet_steps:
        a, b = _fit((obs, pts, mask), y, train, pointnet_steps, 64, encoder=PointNet(pts.shape[-1]))
        print(f"| proprioception + PointNet on the part points (the student) | {a:.4f} | {b:.4f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    c = sub.add_parser("collect")
    c.add_argument("--task", required=True)
    c.add_argument("--episodes", type=int, default=120)
    c.add_argument("--seed", type=int, default=0)
    c.add_argument("--out", required=True)
    f = sub.add_parser("fit")
    f.add_argument("data")
    f.add_argument("--mlp-steps", type=int, default=4000)
    f.add_argument("--pointnet-steps", type=int, default=3000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.cmd == "collect":
        collect(args.task, args.episodes, args.out, args.seed)
    else:
        fit(args.data, args.mlp_steps, args.pointnet_steps)


if __name__ == "__main__":
    main()
