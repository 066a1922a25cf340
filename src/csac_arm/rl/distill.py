"""Teacher-student distillation of a privileged state policy into a camera policy (DAgger,
Ross, Gordon & Bagnell 2011).

The teacher is a trained policy file that reads the simulator's state (``obs`` 'state');
the student reads only what a real robot has: the hand camera's part point cloud (learned
or ground-truth masks, the paper's FCUW sampler) and proprioception. Every step the env's
``state_observation`` gives the teacher its view of the same state, and the teacher's mean
action is the label. Iteration i executes the teacher in a share beta^i of the
episodes (iteration 0: its own trajectories) and the student in the rest, with a little
Gaussian noise on the executed action for coverage; the student (PointNet + actor, the
agent's networks) is then fitted on everything collected so far: squared error of its
mean action, with the PointNet trained through it, and the spread by likelihood with the
mean held, so that CSAC fine-tuning can start from it.

The teacher is a function of the state, unlike the scripted oracle (whose grasp plan and
phase counters are not in any observation, which is why DAgger on the oracle stalled:
results/pilots/README.md). Model selection uses validation episodes on freshly sampled
objects, never the held-out test ids.
"""

from __future__ import annotations

import math
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..common.io import atomic_write_csv, atomic_write_json
from ..common.seeding import seed_everything
from ..envs import state_observation_space
from ..perception.task_estimator import checked_near_clip
from .agent import Agent
from .buffer import ObsAdapter
from .checkpoint import git_commit, load_agent, load_checkpoint, save_checkpoint, save_policy, teacher_provenance
from .config import POINT_OBS, TRAIN_SPLITS, VALIDATION_SEED, TrainConfig
from .dagger import record_iteration
from .env_factory import make_env_for
from .networks import LOG_STD_MAX, LOG_STD_MIN
from .rollout import AgentPolicy, evaluate, run_episode, to_env_action

SAVED_DISTILL_DEFAULTS = {"teacher_episodes": None, "beta": 0.5, "predict": "action", "command": False,
                          "segmenter": "", "near_floor": None,
                          "votes": False, "near_clip": None}
"""DistillConfig fields added after runs were saved, at the value those runs had (iteration 0
as long as the others, the teacher's share halved each iteration), for checkpoints that predate them."""

PREDICT = ("action", "state")


@dataclass(frozen=True)
class DistillConfig:
    """One distillation run."""

    teacher: str
    """Policy file of the teacher (a state-observation policy: `csac-arm train`, shipped)."""
    obs: str = "points"
    """The student's observation: 'points' (learned segmenter) or 'points-gt' (true masks)."""
    sampler: str = "fcua"
    """The student's part point sampler (``perception.sampling.SAMPLER_VARIANTS``)."""
    segmenter: str = ""
    """obs 'points': the segmenter's weights (``TrainConfig.segmenter``; '' the shipped one)."""
    seed: int = 0
    """Seed of everything in the run."""
    iterations: int = 6
    """DAgger iterations (iteration 0 executes the teacher)."""
    episodes: int = 30
    """Episodes collected per iteration."""
    teacher_episodes: int | None = None
    """Episodes of iteration 0, the teacher's own (None: ``episodes``). More of them is more
    objects seen in the states the student should reach (a behaviour-cloning start)."""
    beta: float = 0.5
    """Iteration i executes the teacher in a share beta**i of its episodes (Ross et al.'s
    mixing; 0.5 halves the teacher's share each iteration)."""
    noise: float = 0.1
    """Std of the Gaussian noise on executed actions."""
    epochs: int = 8
    """Passes over the aggregated data after each iteration (at least ``min_updates``)."""
    min_updates: int = 400
    """Fewest gradient steps after each iteration."""
    batch_size: int = 64
    """Minibatch of the student's regression (clouds per step; a PointNet step at 64 clouds x
    160 points costs about 60 ms in bfloat16 on the 2-core CPU, at 128 about twice that)."""
    lr: float = 1e-3
    """Learning rate of the student (Adam, PointNet and actor)."""
    val_episodes: int = 20
    """Validation episodes (deterministic student, sampled objects) after each iteration."""
    centroids: bool = False
    """The student's PointNet feature also carries the part centroids (``AgentConfig.point_centroids``)."""
    command: bool = False
    """The student also reads the operator's command naming the target drawer
    (``TrainConfig.command``)."""
    predict: str = "action"
    """What the camera student learns: 'action' (it imitates the teacher's actions) or 'state'
    (it estimates the teacher's task state and the teacher acts on the estimate: ``rl.estimate``)."""
    train_split: str | None = None
    """Objects of the student's episodes (``TRAIN_SPLITS``), its validation's too
    (``TrainConfig.val_split``); None: the teacher's."""
    near_floor: float | None = None
    """predict 'state': the estimator's loss weighs each frame by 1 / max(tool-to-target
    distance, near_floor) in metres (``perception.task_estimator.estimate_loss``); None weighs
    every frame alike."""
    votes: bool = False
    """predict 'state': the target point is voted by the target part's points (each its position
    plus a predicted offset) instead of regressed from the pooled feature
    (``perception.task_estimator.TaskStateEstimator``'s ``votes``)."""
    near_clip: tuple[float, float] | None = None
    """predict 'state': (distance, radius) in metres, the estimator's rule while it drives and
    is validated (``TaskStateEstimator.near_clip``): within ``distance`` of the tool the target's
    offset from the handle points' centroid is cut to ``radius``; saved in the policy file. So
    DAgger collects the states that the clipped estimate leads to (None: no clip)."""

    def episodes_of(self, iteration: int) -> int:
        """Episodes collected in ``iteration``: ``teacher_episodes`` for iteration 0 where set."""
        return self.teacher_episodes if iteration == 0 and self.teacher_episodes is not None else self.episodes

    def student_config(self, teacher_cfg: TrainConfig) -> TrainConfig:
        """The camera student's run config: the teacher's, observing ``obs`` (the agent
        section of a state student validates only: its teacher's networks act)."""
        agent = replace(teacher_cfg.agent, encoder="auto", compile=False, precision="auto",
                        point_centroids=self.centroids)
        return replace(teacher_cfg, obs=self.obs, sampler=self.sampler, command=self.command,
                       segmenter=self.segmenter, seed=self.seed, train_split=self.train_split or teacher_cfg.train_split,
                       keep_best=False, confirm_episodes=0, demos=None, bc_steps=0, critic_warmup=0, init_policy=None,
                       agent=agent)

    def __post_init__(self):
        if self.obs not in POINT_OBS:
            raise ValueError(f"the student's obs must be one of {POINT_OBS}, got {self.obs!r}")
        if min(self.iterations, self.episodes, self.val_episodes, self.batch_size) < 1:
            raise ValueError(f"need iterations, episodes, val_episodes, batch_size >= 1, got {self}")
        if self.teacher_episodes is not None and self.teacher_episodes < 1:
            raise ValueError(f"need teacher_episodes >= 1 (or None for episodes), got {self.teacher_episodes}")
        if not 0.0 <= self.beta <= 1.0:
            raise ValueError(f"beta is a share of episodes, in [0, 1]; got {self.beta}")
        if self.segmenter and self.obs != "points":
            raise ValueError(f"segmenter {self.segmenter!r} is for the learned masks (obs 'points'), not {self.obs!r}")
        if self.predict not in PREDICT:
            raise ValueError(f"predict must be one of {PREDICT}, got {self.predict!r}")
        if self.predict == "state" and self.centroids:
            raise ValueError("centroids is an option of the action student; the state estimator always has them")
        if self.votes and self.predict != "state":
            raise ValueError("votes is an option of the state estimator: it needs predict 'state'")
        if self.near_floor is not None and (self.predict != "state" or not self.near_floor > 0):
            raise ValueError(f"near_floor weighs the state estimator's frames: it needs predict 'state' and a floor "
                             f"> 0 m, got predict {self.predict!r}, near_floor {self.near_floor}")
        if self.near_clip is not None:
            if self.predict != "state":
                raise ValueError("near_clip is a rule of the state estimator: it needs predict 'state'")
            # a list from JSON or the CLI compares as the tuple
            object.__setattr__(self, "near_clip", checked_near_clip(self.near_clip))
        if self.noise < 0 or self.lr <= 0:
            raise ValueError(f"need noise >= 0 and lr > 0, got {self.noise}, {self.lr}")
        if self.train_split is not None and self.train_split not in TRAIN_SPLITS:
            raise ValueError(f"train_split must be one of {TRAIN_SPLITS} (or None: the teacher's), got {self.train_split!r}")


class TeacherLabelled:
    """Executes the student's (or the teacher's) action; records the teacher's label."""

    def __init__(self, teacher: Agent, teacher_cfg: TrainConfig, student: AgentPolicy, beta, noise, rng):
        self.teacher, self.student, self.beta, self.noise, self.rng = teacher, student, beta, noise, rng
        self.version = teacher_cfg.obs_version
        space = state_observation_space(teacher_cfg.task, self.version)
        self.teacher_adapt = ObsAdapter(space)
        self.labels: list[np.ndarray] = []
        self.last_input: np.ndarray | None = None
        """The teacher's true-state input of the last step (``adapt`` records it)."""

    def reset(self, env) -> None:
        self.base = env.unwrapped
        self.low, self.high = env.action_space.low, env.action_space.high
        self.student.reset(env)
        self.teacher_acts = bool(self.rng.uniform() < self.beta)

    def act(self, obs) -> np.ndarray:
        self.last_input = vec = self.teacher_adapt(self.base.state_observation(self.version))[0]
        label = to_env_action(self.teacher.act(vec, deterministic=True), self.low, self.high).astype(np.float32)
        self.labels.append(label)
        a = label if self.teacher_acts else self.student.act(obs)
        return np.clip(a + self.noise * self.rng.normal(size=a.shape), -1, 1).astype(np.float32)


def regress(agent: Agent, data: dict, labels: np.ndarray, updates: int, batch_size: int, rng, opt) -> float:
    """``updates`` steps of PointNet + actor on (observation, teacher label): squared error of
    the mean action (through the PointNet), likelihood of the spread with the mean held."""
    actor, mse = agent.actor, torch.zeros(())
    t = {k: torch.as_tensor(v) for k, v in data.items()}
    y = torch.as_tensor(labels)
    bf16 = agent.cfg.precision == "bf16"
    for _ in range(updates):
        idx = torch.as_tensor(rng.integers(0, len(y), size=batch_size))
        with torch.autocast(agent.device.type, dtype=torch.bfloat16, enabled=bf16):
            h = actor.body(agent._features(t["obs"][idx], t["points"][idx], t["mask"][idx], agent.encoder))
        h = h.float()
        mean = actor.mean(h)
        a = y[idx]
        mse = (torch.tanh(mean) - a).pow(2).mean()
        log_std = actor.log_std(h.detach()).clamp(LOG_STD_MIN, LOG_STD_MAX)
        u = torch.atanh(a.clamp(-1 + 1e-4, 1 - 1e-4))
        nll = (0.5 * ((u - mean.detach()) / log_std.exp()) ** 2 + log_std).mean()
        opt.zero_grad(set_to_none=True)
        (mse + 1e-3 * nll).backward()
        opt.step()
    return float(mse.detach())


def restore_streams(resume: dict, rng, opt, commit: str) -> list[str]:
    """Restore the checkpoint ``resume``'s optimiser and random streams into ``opt`` and
    ``rng`` (and torch's); the commits the run has run at, this one ``commit`` included."""
    opt.load_state_dict(resume["opt"])
    rng.bit_generator.state = resume["rng"]
    torch.set_rng_state(resume["torch_rng"])
    return resume["commits"] + ([commit] if commit not in resume["commits"] else [])


def loop_state(resume: dict | None, rng, opt, commit: str):
    """(data, labels, history, best, t0, first iteration, commits) of a new run, or of the
    checkpoint ``resume`` (whose optimiser and random streams are restored into ``opt``, ``rng``)."""
    if resume is None:
        return {k: [] for k in ("obs", "points", "mask")}, [], [], None, time.perf_counter(), 0, [commit]
    commits = restore_streams(resume, rng, opt, commit)
    history = resume["history"]
    return ({k: list(v) for k, v in resume["data"].items()}, list(resume["labels"]), history, resume["best"],
            time.perf_counter() - history[-1]["wall_s"], len(history), commits)


def load_teacher(path: str) -> tuple[TrainConfig, Agent, dict]:
    """(config, agent, provenance) of a teacher's policy file; it must read the state."""
    teacher_cfg, teacher = load_agent(path)
    if teacher_cfg.obs != "state":
        raise ValueError(f"the teacher {path} must read the state observation; it reads {teacher_cfg.obs!r}")
    return teacher_cfg, teacher, teacher_provenance(path)


def run_distill(cfg: DistillConfig, out: str | Path, progress: bool = True) -> dict:
    """Distil ``cfg.teacher`` into a point-cloud student in ``out``: policy.pt (the best
    iteration on validation, the shipped policy format), progress.csv and distill.json.
    checkpoint.pt after every iteration (data, labels, student, optimiser, random streams)
    lets the same call resume an interrupted run from its last finished iteration."""
    out = Path(out)
    resume = _resume_state(cfg, out)
    if cfg.predict == "state":
        from .estimate import run_state_distill

        return run_state_distill(cfg, out, resume, progress)
    out.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    teacher_cfg, teacher, teacher_prov = load_teacher(cfg.teacher)
    seed_everything(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    sc = cfg.student_config(teacher_cfg)
    env, val_env = make_env_for(sc, sc.train_split), make_env_for(sc, sc.val_split)
    adapt = ObsAdapter(env.observation_space)
    agent = Agent(adapt.dim, int(env.action_space.shape[0]), sc.agent, adapt.points_shape, total_steps=sc.steps)
    opt = torch.optim.Adam(list(agent.actor.parameters()) + list(agent.encoder.parameters()), lr=cfg.lr)
    data, labels, history, best, t0, start, commits = loop_state(resume, rng, opt, commit)
    if resume is not None:
        agent.actor.load_state_dict(resume["agent"]["actor"])
        agent.encoder.load_state_dict(resume["agent"]["encoder"])
    for it in range(start, cfg.iterations):
        policy = TeacherLabelled(teacher, teacher_cfg, AgentPolicy(agent, adapt), cfg.beta**it, cfg.noise, rng)

        def record(o, a, r, nxt, term, info):
            for k, v in zip(data, adapt(o)):
                data[k].append(v)

        succ = [run_episode(env, policy, seed=int(rng.integers(2**31)), on_step=record).success
                for _ in tqdm(range(cfg.episodes_of(it)), desc=f"distill {sc.task} it{it}", unit="ep", disable=not progress)]
        labels.extend(policy.labels)
        arrays = {k: np.stack(v) for k, v in data.items()}
        y = np.stack(labels).astype(np.float32)
        updates = max(cfg.min_updates, math.ceil(cfg.epochs * len(y) / cfg.batch_size))
        mse = regress(agent, arrays, y, updates, cfg.batch_size, rng, opt)
        val = evaluate(AgentPolicy(agent, adapt), val_env, cfg.val_episodes, seed=VALIDATION_SEED)
        key = record_iteration(history, it, len(y), succ, mse, val, t0, progress)
        if best is None or key > best[0]:
            best = (key, it)
            save_policy(out / "policy.pt", sc, agent, dict(run=str(out), git_commit=commit, method="distill",
                                                           teacher=str(cfg.teacher), teacher_provenance=teacher_prov,
                                                           iteration=it, validation=val,
                                                           note=f"distilled, iteration {it} of {cfg.iterations}"))
        save_checkpoint(out / "checkpoint.pt", dict(
            config=asdict(cfg), data=arrays, labels=y, history=history, best=best, commits=commits,
            agent=dict(actor=agent.actor.state_dict(), encoder=agent.encoder.state_dict()), opt=opt.state_dict(),
            rng=rng.bit_generator.state, torch_rng=torch.get_rng_state()))
        atomic_write_json(out / "distill.json", dict(config=asdict(cfg), git_commit=commits[0],
                                                     resumed_commits=commits[1:], teacher=teacher_prov,
                                                     best_iteration=best[1], history=history))
        atomic_write_csv(out / "progress.csv", history)
    return dict(out=str(out), best_iteration=best[1], history=history)


def _resume_state(cfg: DistillConfig, out: Path) -> dict | None:
    """The checkpoint to resume in ``out`` (None for a new run); a finished run, one made
    with another config, or one without a checkpoint is an error that says so."""
    if not (out / "distill.json").exists():
        return None
    ckpt = out / "checkpoint.pt"
    if not ckpt.is_file():
        raise ValueError(f"{out} already holds a distillation run without a checkpoint to resume; use another --out")
    state = load_checkpoint(ckpt)
    saved = {**SAVED_DISTILL_DEFAULTS, **state.get("config", {})}
    # more iterations than the saved run asked for extend it: DAgger's later iterations only
    # add data, so a run that stopped improving too early can go on where it ended
    diff = {k: (saved.get(k), v) for k, v in asdict(cfg).items() if saved.get(k) != v and k != "iterations"}
    if diff:
        raise ValueError(f"{out} holds a distillation run with other settings (saved, asked): {diff}; "
                         f"use another --out")
    done = len(state["history"])
    if done >= cfg.iterations:
        raise ValueError(f"{out} already holds a finished distillation run ({done} iterations); "
                         f"pass --iterations above {done} to extend it, or use another --out")
    return state
