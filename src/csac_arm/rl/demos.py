"""Demonstrations from the scripted oracle, for demonstration-seeded off-policy training.

``collect_demos`` rolls the oracle out on training instances with Gaussian action
noise (for diversity) through the same env and observation pipeline a run trains on,
and stores flat transitions with reward and cost. ``mixed_batch`` draws a minibatch
half from the demonstrations and half from online data (symmetric sampling, as in
RLPD, Ball et al. 2023); every method sees the same batches, cost critics and
multiplier included.
"""

from __future__ import annotations

import io
import json
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..common.io import atomic_write_bytes
from ..envs.base import REWARD_VERSION
from ..envs.oracle import ScriptedOracle
from .buffer import Batch, ObsAdapter, ReplayBuffer
from .rollout import NoisyPolicy, run_episode


def collect_demos(env, episodes: int, noise: float = 0.1, seed: int = 0, progress: bool = True) -> dict:
    """Transitions of ``episodes`` noisy oracle episodes (seeds seed, seed + 1, ...): arrays
    obs, act, reward, cost, next_obs, done, plus the per-episode success flags."""
    adapt = ObsAdapter(env.observation_space)
    if adapt.points_shape is not None:
        raise ValueError("demonstrations are stored as flat observations: use obs 'state' or a '-frozen' kind")
    policy = NoisyPolicy(ScriptedOracle(), noise, np.random.default_rng(seed))
    rows = {k: [] for k in ("obs", "act", "reward", "cost", "next_obs", "done")}

    def record(obs, a, r, nxt, term, info):
        for k, v in zip(rows, (adapt(obs)[0], a, r, info["cost"], adapt(nxt)[0], term)):
            rows[k].append(v)

    successes = [run_episode(env, policy, seed=seed + ep, on_step=record).success
                 for ep in tqdm(range(episodes), desc="demos", unit="ep", disable=not progress)]
    out = {k: np.asarray(v, dtype=np.float32) for k, v in rows.items()}
    out["success"] = np.asarray(successes)
    return out


def save_demos(path: str | Path, demos: dict, meta: dict) -> Path:
    buf = io.BytesIO()
    np.savez_compressed(buf, **demos, meta=json.dumps(meta))
    return atomic_write_bytes(path, buf.getvalue())


def write_demos(path: str | Path, env, episodes: int, noise: float, seed: int, meta: dict,
                progress: bool = True) -> dict:
    """Collect ``episodes`` noisy oracle episodes on ``env`` and save them to ``path``; the
    meta records ``meta`` plus episodes, noise, seed, obs_dim and the env's energy_beta
    (a run refuses demonstrations made at another energy scale)."""
    demos = collect_demos(env, episodes, noise=noise, seed=seed, progress=progress)
    cfg = env.unwrapped.cfg
    save_demos(path, demos, dict(meta, episodes=episodes, noise=noise, seed=seed, obs_dim=int(demos["obs"].shape[1]),
                                 energy_beta=float(cfg.energy_beta), reward_version=REWARD_VERSION,
                                 reward=asdict(cfg.reward), obs_version=int(env.unwrapped.obs_version)))
    return demos


def check_demos_fit(meta: dict, env, path) -> None:
    """Demonstrations carry rewards and costs: they must have been made with the run's
    reward (form and weights) and energy scale, else the critics learn two tasks at once."""
    cfg = getattr(env.unwrapped, "cfg", None)
    if cfg is None:  # not a task env (tests on Gymnasium envs)
        return
    remake = "re-make them with `csac-arm demos`"
    if meta.get("energy_beta", cfg.energy_beta) != cfg.energy_beta:
        raise ValueError(f"demonstrations {path} carry costs at energy_beta {meta['energy_beta']}, "
                         f"the run's env uses {cfg.energy_beta}: {remake}")
    if meta.get("obs_version", 1) != env.unwrapped.obs_version:
        raise ValueError(f"demonstrations {path} hold observations of version {meta.get('obs_version', 1)}, the "
                         f"run's env gives version {env.unwrapped.obs_version}: {remake}")
    if meta.get("reward_version", 1) != REWARD_VERSION or meta.get("reward", asdict(cfg.reward)) != asdict(cfg.reward):
        raise ValueError(f"demonstrations {path} carry rewards of another reward (version "
                         f"{meta.get('reward_version', 1)}, weights {meta.get('reward')}); the run's env uses version "
                         f"{REWARD_VERSION}, weights {asdict(cfg.reward)}: {remake}")


def load_demos(path: str | Path, obs_dim: int, act_dim: int) -> tuple[ReplayBuffer, dict]:
    """A replay buffer holding the demonstrations of ``path``; checks they fit the run."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"demonstration file {path} not found: make it with `csac-arm demos`")
    try:
        with np.load(path) as z:
            d = {k: z[k] for k in z.files}
        meta = json.loads(str(d.pop("meta")))
    except Exception as err:
        raise ValueError(f"demonstration file {path} is corrupt ({err}); re-make it with `csac-arm demos`") from err
    if d["obs"].shape[1] != obs_dim or d["act"].shape[1] != act_dim:
        raise ValueError(f"demonstrations in {path} have obs {d['obs'].shape[1]} / act {d['act'].shape[1]}, "
                         f"the run needs {obs_dim} / {act_dim} (made for {meta})")
    n = len(d["reward"])
    buf = ReplayBuffer(n, obs_dim, act_dim)
    buf.obs[:], buf.next_obs[:], buf.act[:] = d["obs"], d["next_obs"], d["act"]
    buf.reward[:], buf.cost[:], buf.done[:] = d["reward"], d["cost"], d["done"]
    buf.size, buf.pos = n, 0
    return buf, meta


def mixed_batch(online: ReplayBuffer, demos: ReplayBuffer | None, n: int, demo_fraction: float,
                rng: np.random.Generator, device="cpu") -> Batch:
    """n transitions: round(n * demo_fraction) from the demonstrations, the rest online."""
    if demos is None or demo_fraction <= 0:
        return online.sample(n, rng, device)
    n_demo = int(round(n * demo_fraction))
    a, b = demos.sample(n_demo, rng, device), online.sample(n - n_demo, rng, device)
    return Batch(*(None if x is None else torch.cat([x, y]) for x, y in zip(a, b)))
