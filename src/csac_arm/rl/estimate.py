"""The state route of issue 12: the camera estimates the teacher's task state and the state
policy acts on the estimate (``csac-arm distill --predict state``).

DAgger over the composite policy (Ross et al. 2011, on the estimator): iteration i
executes the teacher on the true state in a share beta**i of its episodes and the
composite (the teacher on the camera's estimate) in the rest, records the part point
cloud, proprioception and the true task state at every step, and fits the estimator
(``perception.task_estimator``) on everything collected so far. The labels are geometry,
not the teacher's actions, so they mean the same on the states the composite reaches as on
the teacher's own. Selection on validation episodes (fresh objects), never the test ids.
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from tqdm import tqdm

from ..common.io import atomic_write_csv, atomic_write_json
from ..common.seeding import seed_everything
from ..envs import state_observation_space
from ..envs.objects import PART_ID
from ..perception.task_estimator import (
    ESTIMATE_DIM,
    TaskStateEstimator,
    check_estimate,
    estimate_dim,
    estimate_loss,
    task_state_from_estimate,
    true_estimate_target,
)
from .buffer import ObsAdapter
from .checkpoint import agent_from_state, git_commit, save_checkpoint
from .config import VALIDATION_SEED, train_config_from_dict
from .dagger import record_iteration
from .distill import load_teacher, loop_state
from .env_factory import make_env_for
from .rollout import evaluate, run_episode, to_env_action

POLICY_KIND = "estimated-state"
"""``kind`` of a policy file that holds a teacher and a task-state estimator."""


def estimate_task_state(estimator: TaskStateEstimator, adapt: ObsAdapter, obs: dict, obs_version: int) -> np.ndarray:
    """The task state (world frame, as ``task_state`` lays it out) the camera observation
    ``obs`` gives: the estimate in the tool frame, mapped with the tool's pose."""
    vec, pts, mask = adapt(obs)
    t = lambda a: torch.as_tensor(a).unsqueeze(0)  # noqa: E731
    est = estimator.predict(t(vec), t(pts), t(mask))[0].numpy()
    return task_state_from_estimate(est, obs["tcp_pose"], obs_version)


class EstimatedStatePolicy:
    """The teacher (a state policy) acting on the camera's estimate of its task state."""

    def __init__(self, teacher, teacher_cfg, estimator: TaskStateEstimator, adapt: ObsAdapter | None = None):
        self.teacher, self.estimator, self.adapt = teacher, estimator, adapt
        self.version = teacher_cfg.obs_version
        check_estimate(estimator.out_dim, self.version)
        space = state_observation_space(teacher_cfg.task, self.version)
        self.teacher_adapt = ObsAdapter(space)
        self.last_estimate: np.ndarray | None = None
        """The last step's task-state estimate (world frame), for diagnostics."""

    def reset(self, env) -> None:
        self.low, self.high = env.action_space.low, env.action_space.high
        if self.adapt is None:
            self.adapt = ObsAdapter(env.observation_space)

    def estimate(self, obs) -> np.ndarray:
        return estimate_task_state(self.estimator, self.adapt, obs, self.version)

    def act(self, obs) -> np.ndarray:
        self.last_estimate = self.estimate(obs)
        vec = self.teacher_adapt(estimated_state_observation(obs, self.last_estimate, self.teacher_adapt.keys))[0]
        return to_env_action(self.teacher.act(vec, deterministic=True), self.low, self.high)


def estimated_state_observation(obs: dict, task: np.ndarray, keys) -> dict:
    """The state observation (``keys``) a camera observation ``obs`` gives: its
    proprioception as it is, ``task`` (the camera's estimate) in place of the simulator's."""
    state = {k: obs[k] for k in keys if k != "task"}
    state["task"] = task
    return state


class EstimatedTaskObservation(gym.ObservationWrapper):
    """A camera env seen as the state env: proprioception as it is and, as the task state,
    the camera's estimate of it (a frozen ``TaskStateEstimator``). An agent trained here
    (``csac-arm finetune``) acts on exactly what the composite policy's teacher reads."""

    def __init__(self, env, estimator: TaskStateEstimator, task: str, obs_version: int):
        super().__init__(env)
        check_estimate(estimator.out_dim, obs_version)
        self.estimator, self.version = estimator.eval(), obs_version
        self.camera_adapt = ObsAdapter(env.observation_space)
        self.observation_space = state_observation_space(task, obs_version)
        self.keys = sorted(self.observation_space.spaces)

    def observation(self, obs):
        task = estimate_task_state(self.estimator, self.camera_adapt, obs, self.version)
        return estimated_state_observation(obs, task, self.keys)


class StateLabelled:
    """Executes the teacher on the true state (share beta) or the composite, with noise;
    records the true estimate target of every visited state."""

    def __init__(self, composite: EstimatedStatePolicy, beta: float, noise: float, rng):
        self.composite, self.beta, self.noise, self.rng = composite, beta, noise, rng
        self.labels: list[np.ndarray] = []

    def reset(self, env) -> None:
        self.base = env.unwrapped
        self.composite.reset(env)
        self.teacher_acts = bool(self.rng.uniform() < self.beta)

    def act(self, obs) -> np.ndarray:
        self.labels.append(true_estimate_target(self.base, self.composite.version))
        c = self.composite
        if self.teacher_acts:
            vec = c.teacher_adapt(self.base.state_observation(c.version))[0]
            a = to_env_action(c.teacher.act(vec, deterministic=True), c.low, c.high)
        else:
            a = c.act(obs)
        return np.clip(a + self.noise * self.rng.normal(size=a.shape), -1, 1).astype(np.float32)


def fit_estimator(est: TaskStateEstimator, data: dict, targets: np.ndarray, updates: int, batch_size: int, rng,
                  opt, near_floor: float | None = None) -> float:
    """``updates`` Adam steps of the estimator on minibatches of (observation, true target);
    ``near_floor``: ``estimate_loss``'s frame weighting by closeness (None: none)."""
    t = {k: torch.as_tensor(v) for k, v in data.items()}
    y, loss = torch.as_tensor(targets), torch.zeros(())
    for _ in range(updates):
        idx = torch.as_tensor(rng.integers(0, len(y), size=batch_size))
        loss = estimate_loss(est, t["obs"][idx], t["points"][idx], t["mask"][idx], y[idx], near_floor)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return float(loss.detach())


ERROR_KEYS = ("target_err_m", "anchor_err_m", "progress_err")


def target_error(est: TaskStateEstimator, data: dict, targets: np.ndarray) -> dict:
    """Medians over frames of the estimate's errors: target point (m), anchor (m), progress."""
    with torch.no_grad():
        p = est.predict(*(torch.as_tensor(data[k]) for k in ("obs", "points", "mask"))).numpy()
    return dict(target_err_m=float(np.median(np.linalg.norm(p[:, 0:3] - targets[:, 0:3], axis=1))),
                anchor_err_m=float(np.median(np.linalg.norm(p[:, 12:15] - targets[:, 12:15], axis=1))),
                progress_err=float(np.median(np.abs(p[:, 16] - targets[:, 16]))))


def save_estimated_policy(path: Path, cfg, est: TaskStateEstimator, teacher_file: str, provenance: dict) -> None:
    """A deployable file: the camera's config, the estimator, and the teacher's own policy file."""
    save_checkpoint(Path(path), dict(
        kind=POLICY_KIND, config=asdict(cfg), provenance=provenance,
        estimator=dict(weights=est.state_dict(), flat_dim=est.flat_dim, point_dim=est.point_dim,
                       target_class=est.target_class, votes=est.votes, near_clip=est.near_clip,
                       out_dim=est.out_dim),
        teacher=torch.load(teacher_file, map_location="cpu", weights_only=False)))


def estimator_from_state(e: dict) -> TaskStateEstimator:
    """The (evaluation-mode) estimator of a policy file's 'estimator' entry."""
    est = TaskStateEstimator(e["flat_dim"], e["point_dim"], e["target_class"], votes=e.get("votes", False),
                             near_clip=e.get("near_clip"), out_dim=e.get("out_dim", ESTIMATE_DIM))
    est.load_state_dict(e["weights"])
    return est.eval()


ESTIMATOR_INPUTS = ("task", "obs", "obs_version", "sampler", "segmenter", "command", "control_mode")
"""What an estimator was fitted on and a run that uses it (``TrainConfig.estimator``) must share."""


def read_estimated_policy_file(path: str | Path) -> dict:
    """The saved dict of an estimated-state policy file; any other file is an error naming it."""
    state = torch.load(path, map_location="cpu", weights_only=False) if Path(path).is_file() else None
    if not isinstance(state, dict) or state.get("kind") != POLICY_KIND:
        raise ValueError(f"{path} is not an estimated-state policy file (csac-arm distill --predict state)")
    return state


def load_estimator(path: str | Path, cfg) -> TaskStateEstimator:
    """The estimator of the estimated-state policy file ``path``, for a run whose config
    ``cfg`` must observe as it was fitted (``ESTIMATOR_INPUTS``)."""
    state = read_estimated_policy_file(path)
    fitted = train_config_from_dict(state["config"], saved=True)
    diff = {k: (getattr(fitted, k), getattr(cfg, k)) for k in ESTIMATOR_INPUTS if getattr(fitted, k) != getattr(cfg, k)}
    if diff:
        raise ValueError(f"estimator {path} was fitted on other observations (fitted, this run): {diff}")
    return estimator_from_state(state["estimator"])


def load_estimated_policy(path: str | Path):
    """(the camera's TrainConfig, EstimatedStatePolicy) of a file ``save_estimated_policy`` wrote."""
    state = read_estimated_policy_file(path)
    est = estimator_from_state(state["estimator"])
    teacher_cfg, teacher = agent_from_state(state["teacher"], f"{path}'s teacher")
    return train_config_from_dict(state["config"], saved=True), EstimatedStatePolicy(teacher, teacher_cfg, est)


def with_teacher(path: str | Path, teacher_file: str | Path, out: str | Path) -> None:
    """An estimated-state policy file ``out``: the file ``path``'s camera estimator with the
    state policy ``teacher_file`` acting on it. The labels are geometry, but DAgger fitted
    them on the states its own teacher visits, and another teacher drives elsewhere: on the
    drawer both teachers tried lost 14-63 points (results/adapt/README.md). A quick test of a
    teacher, not a substitute for its own distillation. The teacher must read the same task
    state as the old one."""
    from .distill import load_teacher

    state = read_estimated_policy_file(path)
    old_cfg, _ = agent_from_state(state["teacher"], f"{path}'s teacher")
    new_cfg, _, prov = load_teacher(str(teacher_file))
    if (new_cfg.task, new_cfg.obs_version) != (old_cfg.task, old_cfg.obs_version):
        raise ValueError(f"teacher {teacher_file} reads {new_cfg.task!r} at obs version {new_cfg.obs_version}; the "
                         f"estimator of {path} estimates {old_cfg.task!r} at version {old_cfg.obs_version}")
    provenance = dict(state["provenance"], teacher=str(teacher_file), teacher_provenance=prov, estimator_from=str(path),
                      note=f"the estimator of {path} with the teacher {teacher_file}")
    save_checkpoint(Path(out), dict(state, provenance=provenance,
                                    teacher=torch.load(teacher_file, map_location="cpu", weights_only=False)))


def run_state_distill(cfg, out: str | Path, resume: dict | None, progress: bool = True) -> dict:
    """``run_distill`` for ``cfg.predict == 'state'``: estimator.pt-style policy.pt (the best
    iteration on validation), progress.csv, distill.json and a resumable checkpoint.pt."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    teacher_cfg, teacher, teacher_prov = load_teacher(cfg.teacher)
    seed_everything(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    sc = cfg.student_config(teacher_cfg)
    env, val_env = make_env_for(sc, sc.train_split), make_env_for(sc, sc.val_split)
    adapt = ObsAdapter(env.observation_space)
    env.reset(seed=cfg.seed)
    target_class = PART_ID[env.unwrapped.scene.obj.target_part]
    est = TaskStateEstimator(adapt.dim, adapt.points_shape[1], target_class, votes=cfg.votes,
                             near_clip=cfg.near_clip, out_dim=estimate_dim(teacher_cfg.obs_version))
    opt = torch.optim.Adam(est.parameters(), lr=cfg.lr)
    if resume is not None:
        est.load_state_dict(resume["estimator"])
    data, labels, history, best, t0, start, commits = loop_state(resume, rng, opt, commit)
    composite = EstimatedStatePolicy(teacher, teacher_cfg, est, adapt)
    for it in range(start, cfg.iterations):
        policy = StateLabelled(composite, cfg.beta**it, cfg.noise, rng)
        n_before = len(labels)

        def record(o, a, r, nxt, term, info):
            for k, v in zip(data, adapt(o)):
                data[k].append(v)

        est.eval()
        succ = [run_episode(env, policy, seed=int(rng.integers(2**31)), on_step=record).success
                for _ in tqdm(range(cfg.episodes_of(it)), desc=f"estimate {sc.task} it{it}", unit="ep",
                              disable=not progress)]
        labels.extend(policy.labels)
        arrays = {k: np.stack(v) for k, v in data.items()}
        y = np.stack(labels).astype(np.float32)
        new = {k: v[n_before:] for k, v in arrays.items()}
        # on frames not yet fitted: the estimate's error where the composite now drives
        before = target_error(est, new, y[n_before:]) if it > 0 else dict.fromkeys(ERROR_KEYS, float("nan"))
        if it == 0:
            est.set_normalisation(arrays["obs"], arrays["points"], arrays["mask"], y)
        updates = max(cfg.min_updates, math.ceil(cfg.epochs * len(y) / cfg.batch_size))
        est.train()
        loss = fit_estimator(est, arrays, y, updates, cfg.batch_size, rng, opt, cfg.near_floor)
        est.eval()
        fitted = target_error(est, arrays, y)
        val = evaluate(composite, val_env, cfg.val_episodes, seed=VALIDATION_SEED)
        key = record_iteration(history, it, len(y), succ, loss, val, t0, progress)
        history[-1].update({f"fit_{k}": v for k, v in fitted.items()}, **{f"new_{k}": v for k, v in before.items()})
        if progress:
            tqdm.write(f"  estimate error: fitted {fitted}, on the new frames before fitting {before}")
        if best is None or key > best[0]:
            best = (key, it)
            save_estimated_policy(out / "policy.pt", sc, est, cfg.teacher, dict(
                run=str(out), git_commit=commit, method="distill-state", teacher=str(cfg.teacher),
                teacher_provenance=teacher_prov, iteration=it,
                validation=val, note=f"teacher on the camera's task-state estimate, iteration {it} of {cfg.iterations}"))
        save_checkpoint(out / "checkpoint.pt", dict(
            config=asdict(cfg), data=arrays, labels=y, history=history, best=best, commits=commits,
            agent={}, estimator=est.state_dict(), opt=opt.state_dict(), rng=rng.bit_generator.state,
            torch_rng=torch.get_rng_state()))
        atomic_write_json(out / "distill.json", dict(config=asdict(cfg), git_commit=commits[0],
                                                     resumed_commits=commits[1:], teacher=teacher_prov,
                                                     best_iteration=best[1], history=history))
        atomic_write_csv(out / "progress.csv", history)
    return dict(out=str(out), best_iteration=best[1], history=history)
