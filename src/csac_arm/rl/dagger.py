"""DAgger (Ross, Gordon & Bagnell 2011): a student policy trained on the teacher's labels of
the states the student itself visits, so that it learns to recover from its own mistakes
instead of only imitating the teacher's trajectories (behaviour cloning's covariate shift).

The teacher is the scripted oracle reading its phase from the state every step
(``phase_from_state``: gripped, on the site, on the approach line, else the pregrasp move,
re-planned when the part moved), so that its label of a state the student reached is what
it would do there, not what its own history says. Iteration i executes the teacher in a
share beta = 0.5^i of the episodes (iteration 0: plain BC data) and the student in the
rest, with a little Gaussian noise on the executed actions, for coverage. The student is
the agent's actor (a tanh-Gaussian MLP): its mean is fitted to the labels by squared
error (the deterministic action is what is deployed), its spread by likelihood with the
mean held, so that RL fine-tuning can start from it.

Model selection uses validation episodes on freshly sampled objects (never the held-out
test ids). Every executed transition is kept with its reward and cost in a demonstration
file that `csac-arm train --demos` reads.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..common.io import atomic_write_csv, atomic_write_json
from ..common.seeding import seed_everything
from ..envs.base import REWARD_VERSION
from ..envs.oracle import ScriptedOracle
from .agent import Agent
from .buffer import ObsAdapter
from .checkpoint import git_commit, save_policy
from .config import VALIDATION_SEED, TrainConfig
from .demos import save_demos
from .env_factory import make_env_for
from .networks import LOG_STD_MAX, LOG_STD_MIN
from .rollout import AgentPolicy, evaluate, run_episode


@dataclass(frozen=True)
class DaggerConfig:
    """One DAgger run."""

    train: TrainConfig = field(default_factory=TrainConfig)
    """Task, observation, control mode, seed and the actor's architecture (``train.agent``)."""
    iterations: int = 8
    """DAgger iterations (iteration 0 executes the teacher)."""
    episodes: int = 40
    """Episodes collected per iteration."""
    noise: float = 0.1
    """Std of the Gaussian noise on executed actions (coverage around the visited states)."""
    epochs: int = 30
    """Passes over the aggregated data after each iteration (at least ``min_updates``)."""
    min_updates: int = 1500
    """Fewest gradient steps after each iteration."""
    batch_size: int = 256
    """Minibatch of the student's regression."""
    lr: float = 1e-3
    """Learning rate of the student (Adam)."""
    val_episodes: int = 30
    """Validation episodes (deterministic student) after each iteration; the best is kept."""

    def __post_init__(self):
        if self.iterations < 1 or self.episodes < 1 or self.val_episodes < 1:
            raise ValueError(f"need iterations, episodes and val_episodes >= 1, got {self.iterations}, "
                             f"{self.episodes}, {self.val_episodes}")
        if self.noise < 0 or self.lr <= 0 or self.batch_size < 1:
            raise ValueError(f"need noise >= 0, lr > 0, batch_size >= 1, got {self.noise}, {self.lr}, {self.batch_size}")


class _Labelled:
    """Executes the student's (or the teacher's) action and records the teacher's label of
    every visited state."""

    def __init__(self, teacher: ScriptedOracle, student: AgentPolicy, beta: float, noise: float, rng):
        self.teacher, self.student, self.beta, self.noise, self.rng = teacher, student, beta, noise, rng
        self.labels: list[np.ndarray] = []

    def reset(self, env) -> None:
        self.teacher.reset(env)
        self.student.reset(env)
        self.teacher_acts = bool(self.rng.uniform() < self.beta)  # who acts this episode

    def act(self, obs) -> np.ndarray:
        label = np.clip(self.teacher.act(obs), -1, 1).astype(np.float32)
        self.labels.append(label)
        a = label if self.teacher_acts else self.student.act(obs)
        return np.clip(a + self.noise * self.rng.normal(size=a.shape), -1, 1).astype(np.float32)


def regress(agent: Agent, obs: np.ndarray, labels: np.ndarray, updates: int, batch_size: int, rng,
            opt: torch.optim.Optimizer) -> float:
    """``updates`` steps of the student on (obs, teacher label): squared error of its mean
    action, likelihood of its spread around that (mean held). Returns the last mean error."""
    actor, mse = agent.actor, torch.zeros(())
    o_all, a_all = torch.as_tensor(obs), torch.as_tensor(labels)
    for _ in range(updates):
        idx = torch.as_tensor(rng.integers(0, len(obs), size=batch_size))
        o, a = o_all[idx], a_all[idx]
        h = actor.body(o)
        mean = actor.mean(h)
        mse = (torch.tanh(mean) - a).pow(2).mean()
        log_std = actor.log_std(h.detach()).clamp(LOG_STD_MIN, LOG_STD_MAX)
        u = torch.atanh(a.clamp(-1 + 1e-4, 1 - 1e-4))
        nll = (0.5 * ((u - mean.detach()) / log_std.exp()) ** 2 + log_std).mean()
        opt.zero_grad(set_to_none=True)
        (mse + 1e-3 * nll).backward()
        opt.step()
    return float(mse.detach())


def record_iteration(history: list, it: int, samples: int, succ, mse: float, val: dict, t0: float,
                     progress: bool) -> tuple[float, float]:
    """Append one DAgger iteration's row (collection, fit, validation) to ``history``, print
    it, and return its selection key: validation success, then lower energy."""
    row = dict(iteration=it, samples=samples, collect_success=float(np.mean(succ)), mse=mse,
               wall_s=time.perf_counter() - t0, **{f"val_{k}": v for k, v in val.items()})
    history.append(row)
    if progress:
        tqdm.write(f"it {it}: {samples} samples, collect success {row['collect_success']:.2f}, mse {mse:.4f}, "
                   f"validation success {val['success_rate']:.2f}, energy {val['energy']:.1f}")
    return val["success_rate"], -val["energy"]


def run_dagger(cfg: DaggerConfig, out: str | Path, progress: bool = True) -> dict:
    """Train a student by DAgger into ``out``: policy.pt (the best iteration on validation),
    demos.npz (every executed transition with reward and cost), progress.csv and
    dagger.json (per-iteration validation metrics)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    tc = cfg.train
    seed_everything(tc.seed)
    rng = np.random.default_rng(tc.seed)
    env, val_env = make_env_for(tc, tc.train_split), make_env_for(tc, tc.val_split)
    adapt = ObsAdapter(env.observation_space)
    if adapt.points_shape is not None:
        raise ValueError("DAgger here trains flat-observation students: obs 'state' or a '-frozen' kind")
    agent = Agent(adapt.dim, int(env.action_space.shape[0]), tc.agent, total_steps=tc.steps)
    opt = torch.optim.Adam(agent.actor.parameters(), lr=cfg.lr)
    labels, trans = [], {k: [] for k in ("obs", "act", "reward", "cost", "next_obs", "done")}
    history, best, t0 = [], None, time.perf_counter()
    for it in range(cfg.iterations):
        policy = _Labelled(ScriptedOracle(phase_from_state=True), AgentPolicy(agent, adapt), 0.5 ** it, cfg.noise, rng)

        def record(o, a, r, nxt, term, info):
            for k, v in zip(trans, (adapt(o)[0], a, r, info["cost"], adapt(nxt)[0], term)):
                trans[k].append(v)

        succ = []
        for _ in tqdm(range(cfg.episodes), desc=f"dagger {tc.task} it{it}", unit="ep", disable=not progress):
            succ.append(run_episode(env, policy, seed=int(rng.integers(2**31)), on_step=record).success)
        labels.extend(policy.labels)
        x, y = np.stack(trans["obs"]).astype(np.float32), np.stack(labels).astype(np.float32)
        updates = max(cfg.min_updates, math.ceil(cfg.epochs * len(x) / cfg.batch_size))
        mse = regress(agent, x, y, updates, cfg.batch_size, rng, opt)
        val = evaluate(AgentPolicy(agent, adapt), val_env, cfg.val_episodes, seed=VALIDATION_SEED)
        key = record_iteration(history, it, len(x), succ, mse, val, t0, progress)
        if best is None or key > best[0]:
            best = (key, it)
            save_policy(out / "policy.pt", tc, agent, dict(run=str(out), git_commit=git_commit(), method="dagger",
                                                           iteration=it, validation=val,
                                                           note=f"DAgger iteration {it} of {cfg.iterations}"))
        atomic_write_json(out / "dagger.json", dict(config=asdict(cfg), best_iteration=best[1], history=history))
    arrays = {k: np.asarray(v, dtype=np.float32) for k, v in trans.items()}
    arrays["success"] = np.zeros(0, bool)  # per-episode flags are in dagger.json
    save_demos(out / "demos.npz", arrays, dict(task=tc.task, obs=tc.obs, control_mode=tc.control_mode,
                                              split=tc.train_split, source="dagger", seed=tc.seed,
                                              obs_dim=int(arrays["obs"].shape[1]),
                                              energy_beta=float(env.unwrapped.cfg.energy_beta),
                                              reward_version=REWARD_VERSION, reward=asdict(env.unwrapped.cfg.reward),
                                              obs_version=int(env.unwrapped.obs_version)))
    atomic_write_csv(out / "progress.csv", history)
    return dict(out=str(out), best_iteration=best[1], history=history)
