"""Pretraining of a frozen point encoder: PointNet + a small head regress the privileged
task state from the sampled part points, so that RL on CPU can keep the 128-d feature.

Targets (all in the tool frame, the frame of the points): the target part's grasp
point (3, m), the joint's anchor (3, m), the joint axis (3, unit), and the articulation
progress (1). Frames come from the envs: oracle rollouts with action noise (and
purely random steps), on training instances for fitting and held-out instances for
the reported error.
"""

from __future__ import annotations

import io
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn
from tqdm import tqdm

from ..common.io import atomic_write_bytes
from ..common.seeding import seed_everything
from ..envs import TASK_NAMES, make_env
from ..envs.oracle import ScriptedOracle
from .lifting import from_world
from .loading import DEFAULT_ENCODER
from .pointnet import PointNet
from .sampling import SamplerConfig
from .wrapper import PartPointCloudWrapper

TARGET_NAMES = ("grasp_x", "grasp_y", "grasp_z", "anchor_x", "anchor_y", "anchor_z", "axis_x", "axis_y", "axis_z",
                "progress")


@dataclass(frozen=True)
class PretrainConfig:
    """Encoder pretraining settings."""

    episodes: int = 40
    """Episodes per task collected on training instances (test: a quarter of it)."""
    noise: float = 0.3
    """Std of the Gaussian noise added to the oracle's actions."""
    random_fraction: float = 0.3
    """Fraction of steps taken with a uniform random action instead."""
    epochs: int = 60
    """Passes over the collected frames."""
    batch_size: int = 256
    lr: float = 1e-3
    seed: int = 0


def task_targets(env) -> np.ndarray:
    """Privileged regression targets (10,) of the current state, in the tool frame."""
    base = env.unwrapped
    d, sc = base.data, base.scene
    pos, rot = d.site_xpos[sc.tcp_site], d.site_xmat[sc.tcp_site].reshape(3, 3)
    grasp = from_world(base.target_point(), pos, rot)
    anchor = from_world(d.xanchor[sc.obj_joint], pos, rot)
    axis = d.xaxis[sc.obj_joint] @ rot
    q_ref, q_goal = base.goal
    progress = (d.qpos[sc.obj_qpos] - q_ref) / (q_goal - q_ref)
    return np.concatenate([grasp, anchor, axis, [np.clip(progress, -0.5, 1.5)]]).astype(np.float32)


def collect(split: str, episodes: int, cfg: PretrainConfig, sampler: SamplerConfig, seed: int,
            progress: bool = True) -> dict[str, np.ndarray]:
    """Frames (points, mask, targets) from noisy oracle rollouts on every task."""
    rng = np.random.default_rng(seed)
    points, masks, targets = [], [], []
    for t, task in enumerate(TASK_NAMES):
        env = PartPointCloudWrapper(make_env(task, obs_mode="rgbd", split=split), sampler=sampler, seed=seed + t)
        oracle = ScriptedOracle()
        for _ in tqdm(range(episodes), desc=f"collect {split} {task}", disable=not progress):
            obs, _ = env.reset(seed=int(rng.integers(2**31)))
            oracle.reset(env)
            while True:
                points.append(obs["points"])
                masks.append(np.repeat(obs["part_present"], sampler.n_points))
                targets.append(task_targets(env))
                a = oracle.act(obs)
                if rng.uniform() < cfg.random_fraction:
                    a = rng.uniform(-1, 1, size=a.shape)
                else:
                    a = np.clip(a + cfg.noise * rng.normal(size=a.shape), -1, 1)
                obs, _, term, trunc, _ = env.step(a)
                if term or trunc:
                    break
        env.close()
    return dict(points=np.stack(points), mask=np.stack(masks).astype(bool), targets=np.stack(targets))


class EncoderRegressor(nn.Module):
    def __init__(self, in_dim: int, n_targets: int = len(TARGET_NAMES)):
        super().__init__()
        self.encoder = PointNet(in_dim)
        self.head = nn.Sequential(nn.Linear(self.encoder.feature_dim, 128), nn.ReLU(), nn.Linear(128, n_targets))

    def forward(self, points, mask):
        return self.head(self.encoder(points, mask))


def target_errors(pred: np.ndarray, true: np.ndarray) -> dict:
    """Median errors: grasp and anchor position (m), axis angle (deg), progress (abs)."""
    axis_p = pred[:, 6:9] / np.maximum(np.linalg.norm(pred[:, 6:9], axis=1, keepdims=True), 1e-9)
    cos = np.clip((axis_p * true[:, 6:9]).sum(1), -1, 1)
    return dict(grasp_m=float(np.median(np.linalg.norm(pred[:, :3] - true[:, :3], axis=1))),
                anchor_m=float(np.median(np.linalg.norm(pred[:, 3:6] - true[:, 3:6], axis=1))),
                axis_deg=float(np.median(np.degrees(np.arccos(cos)))),
                progress=float(np.median(np.abs(pred[:, 9] - true[:, 9]))))


def pretrain_encoder(out: str | Path = DEFAULT_ENCODER, cfg: PretrainConfig = PretrainConfig(),
                     sampler: SamplerConfig = SamplerConfig(), progress: bool = True) -> dict:
    # threads: the process's (csac-arm --threads), so that it can share the cores with another job
    seed_everything(cfg.seed)
    t0 = time.perf_counter()
    train = collect("train", cfg.episodes, cfg, sampler, cfg.seed, progress)
    test = collect("test", max(1, cfg.episodes // 4), cfg, sampler, cfg.seed + 1000, progress)
    collect_s = time.perf_counter() - t0
    dim = train["points"].shape[-1]
    model = EncoderRegressor(dim)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr)
    tensors = {k: torch.from_numpy(v) for k, v in train.items()}
    n = tensors["points"].shape[0]
    scale = torch.tensor([1.0] * 9 + [0.5])  # progress spans ~1, positions ~0.5 m: weigh them alike
    gen = torch.Generator().manual_seed(cfg.seed)
    for _ in tqdm(range(cfg.epochs), desc="pretrain encoder", disable=not progress):
        order = torch.randperm(n, generator=gen)
        for s in range(0, n, cfg.batch_size):
            idx = order[s:s + cfg.batch_size]
            pred = model(tensors["points"][idx], tensors["mask"][idx])
            loss = (((pred - tensors["targets"][idx]) / scale) ** 2).mean()
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
    model.eval()
    with torch.inference_mode():
        def predict(d):
            return model(torch.from_numpy(d["points"]), torch.from_numpy(d["mask"])).numpy()

        res = dict(train_frames=int(n), test_frames=int(test["points"].shape[0]),
                   train_error=target_errors(predict(train), train["targets"]),
                   test_error=target_errors(predict(test), test["targets"]),
                   collect_seconds=collect_s, total_seconds=time.perf_counter() - t0,
                   config=asdict(cfg), sampler=asdict(sampler))
    buf = io.BytesIO()
    torch.save(dict(encoder=model.encoder.state_dict(), head=model.head.state_dict(), in_dim=dim, result=res), buf)
    atomic_write_bytes(out, buf.getvalue())
    return res
