"""Experiment grids: a config file names tasks x methods x inits x seeds and the training
protocol shared by every trial; ``run_grid`` runs the trials (sequentially, or on Ray Tune),
skipping finished ones, and writes each trial's held-out evaluation.

A grid writes ``RUNS/experiment-<name>.json``; a trial's folder is ``RUNS/<task>/<method>-<init>/seed<k>``: the trainer's files
(config.json with the git commit, checkpoint.pt, progress.csv, tb/) plus ``eval.json``
(the final evaluation; its presence marks the trial finished) and ``val.json`` (the
validation evaluation that selects shipped policies), and for a run that kept its best
periodic policy (``keep_best``: best.pt) the same two of it, ``best_eval.json`` and
``best_val.json``. Re-running a grid resumes unfinished trials from their last checkpoint.
"""

from __future__ import annotations

import json
import time
from dataclasses import asdict, dataclass, field, fields, replace
from pathlib import Path

from ..common.io import atomic_write_json
from ..envs import TASK_NAMES
from ..envs.base import REWARD_VERSION
from ..rl.config import METHODS, VALIDATION_SEED, AgentConfig, TrainConfig, train_config_from_dict

INITS = ("demo", "scratch")
"""How a trial starts: demonstration-seeded, or from scratch."""


@dataclass(frozen=True)
class ExperimentConfig:
    """One experiment: the grid and the protocol of every trial in it."""

    name: str
    """Names the experiment (the runs folder defaults to runs/<name>)."""
    tasks: tuple[str, ...] = TASK_NAMES
    """Task short names."""
    methods: tuple[str, ...] = METHODS
    """'sac', 'sac-penalty', 'csac'."""
    inits: tuple[str, ...] = ("demo",)
    """'demo' (demonstration-seeded: demos, BC warm start, critic warm-up as in `train`) and/or
    'scratch' (plain off-policy training from uniform random actions)."""
    seeds: tuple[int, ...] = (0, 1, 2)
    """Training seeds."""
    eval_episodes: int = 50
    """Final evaluation episodes per trial (held-out objects; the paper: 50)."""
    eval_split: str = "test"
    """Object split of the final evaluation."""
    val_episodes: int = 20
    """Validation episodes per finished trial (``val.json``: objects sampled afresh from
    seed ``VALIDATION_SEED``, never a test id): what policies are selected on."""
    demo_episodes: int = 200
    """Oracle episodes per task in the demonstration file (made once per task if missing)."""
    demo_noise: float = 0.1
    """Gaussian action noise of the demonstrations."""
    train: dict = field(default_factory=dict)
    """TrainConfig fields shared by every trial (demo-seeded trials)."""
    scratch: dict = field(default_factory=dict)
    """TrainConfig fields that replace ``train``'s in 'scratch' trials (demo options are off there)."""
    agent: dict = field(default_factory=dict)
    """AgentConfig fields shared by every trial (the method is set per trial)."""
    task_agent: dict = field(default_factory=dict)
    """AgentConfig fields per task, over ``agent``'s: {task: {field: value}}, e.g. a budget
    in the units of that task's cost (a valve turn costs a third of a door opening)."""
    cpus_per_trial: float = 1.0
    """Ray Tune resources per trial (CPUs); torch uses this many threads in the trial."""
    gpus_per_trial: float = 0.0
    """Ray Tune resources per trial (GPUs); > 0 puts the networks on CUDA."""

    def __post_init__(self):
        bad = [t for t in self.tasks if t not in TASK_NAMES]
        bad += [m for m in self.methods if m not in METHODS]
        bad += [i for i in self.inits if i not in INITS]
        if bad:
            raise ValueError(f"experiment {self.name!r}: unknown task/method/init {bad}; known: "
                             f"{TASK_NAMES}, {METHODS}, {INITS}")
        if not self.seeds or not self.tasks or not self.methods or not self.inits:
            raise ValueError(f"experiment {self.name!r}: empty grid")
        if self.eval_episodes <= 0 or self.demo_episodes <= 0 or self.cpus_per_trial <= 0:
            raise ValueError(f"experiment {self.name!r}: eval_episodes, demo_episodes, cpus_per_trial must be > 0")
        known_t = {f.name for f in fields(TrainConfig)} - {"task", "seed", "agent"}
        known_a = {f.name for f in fields(AgentConfig)} - {"method"}
        stray = sorted(set(self.task_agent) - set(self.tasks))
        if stray:
            raise ValueError(f"experiment {self.name!r}: task_agent names task(s) {stray} that are not in its tasks "
                             f"{list(self.tasks)}")
        for what, d, known in (("train", self.train, known_t), ("scratch", self.scratch, known_t),
                               ("agent", self.agent, known_a),
                               *((f"task_agent[{t}]", d, known_a) for t, d in self.task_agent.items())):
            unknown = sorted(set(d) - known)
            if unknown:
                raise ValueError(f"experiment {self.name!r}: unknown {what} field(s) {unknown}; known: {sorted(known)}")
        for trial in self.trials():  # every trial's config must itself be valid
            self.train_config(*trial, demos="x" if trial[2] == "demo" else None)

    def trials(self) -> list[tuple[str, str, str, int]]:
        """(task, method, init, seed) for every trial, in run order (seeds innermost)."""
        return [(t, m, i, s) for i in self.inits for t in self.tasks for m in self.methods for s in self.seeds]

    def train_config(self, task: str, method: str, init: str, seed: int, demos: str | None) -> TrainConfig:
        agent = (dict(self.agent, **self.task_agent.get(task, {}), method=method)
                 | ({"device": "cuda"} if self.gpus_per_trial > 0 else {}))
        kw = dict(self.train)
        if init == "scratch":
            kw.update(demos=None, bc_steps=0, critic_warmup=0)
            kw.update(self.scratch)
            agent["bc_weight"] = 0.0
        else:
            kw["demos"] = demos
        return train_config_from_dict(dict(kw, task=task, seed=seed, agent=agent))


def experiment_from_dict(raw: dict, where: str = "experiment config") -> ExperimentConfig:
    """An ExperimentConfig from its JSON form; unknown fields are an error naming them."""
    raw = dict(raw)
    raw.pop("comment", None)
    known = {f.name for f in fields(ExperimentConfig)}
    unknown = sorted(set(raw) - known)
    if unknown:
        raise ValueError(f"{where}: unknown field(s) {unknown}; known: {sorted(known)}")
    for k in ("tasks", "methods", "inits", "seeds"):
        if k in raw:
            raw[k] = tuple(raw[k])
    try:
        return ExperimentConfig(**raw)
    except TypeError as err:
        raise ValueError(f"{where}: {err}") from err


def load_experiment(path: str | Path) -> ExperimentConfig:
    """An ExperimentConfig from a JSON file, validated; errors name the file and the field."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"experiment config {path} not found")
    try:
        raw = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ValueError(f"experiment config {path} is not valid JSON: {err}") from err
    return experiment_from_dict(raw, f"experiment config {path}")


def trial_dir(runs: Path, task: str, method: str, init: str, seed: int) -> Path:
    """RUNS/<task>/<method>-<init>/seed<k>: the folder of one trial (``parse_trial_dir`` reads it back)."""
    return Path(runs) / task / f"{method}-{init}" / f"seed{seed}"


def parse_trial_dir(path: Path) -> tuple[str, str, str, int] | None:
    """(task, method, init, seed) of a folder made by ``trial_dir``; None for any other folder."""
    path = Path(path)
    method, _, init = path.parent.name.rpartition("-")
    task, seed = path.parent.parent.name, path.name.removeprefix("seed")
    if task not in TASK_NAMES or method not in METHODS or init not in INITS or not seed.isdigit():
        return None
    return task, method, init, int(seed)


def demo_file(runs: Path, exp: ExperimentConfig, cfg: TrainConfig) -> Path:
    """The task's demonstration file (on the run's training split), made deterministically
    (seed 0) when missing."""
    task, obs, control_mode, split = cfg.task, cfg.obs, cfg.control_mode, cfg.train_split
    # The reward's and the observation's versions are in the name: older ones are made anew.
    v1 = "" if cfg.obs_version == 1 else f"-o{cfg.obs_version}"  # version-1 files keep their names
    path = Path(runs) / "demos" / f"{task}-{obs}-{control_mode}-{split}-{exp.demo_episodes}-r{REWARD_VERSION}{v1}.npz"
    if not path.exists():
        from ..rl.demos import write_demos
        from ..rl.env_factory import make_env_for

        write_demos(path, make_env_for(cfg, split), exp.demo_episodes, noise=exp.demo_noise, seed=0,
                    meta=dict(task=task, obs=obs, control_mode=control_mode, split=split))
    return path


def run_trial(exp: ExperimentConfig, runs: str | Path, task: str, method: str, init: str, seed: int,
              progress: bool = False) -> dict:
    """Train (or resume) one trial and evaluate it; returns the eval.json content."""
    import torch

    from .evaluate import evaluate_checkpoint

    torch.set_num_threads(max(1, int(exp.cpus_per_trial)))
    runs = Path(runs)
    out = trial_dir(runs, task, method, init, seed)
    done = out / "eval.json"
    base = exp.train_config(task, method, init, seed, demos=None if init == "scratch" else "x")
    if done.exists():
        _evaluate_best(exp, out, base.val_split)  # a trial finished by code older than these files gets them now
        return json.loads(done.read_text())
    demos = str(demo_file(runs, exp, base)) if init == "demo" else None
    cfg = replace(base, demos=demos)
    from ..rl.trainer import Trainer

    t0 = time.time()
    Trainer(cfg, out, progress=progress).train()
    wall = time.time() - t0
    if exp.val_episodes > 0:
        val = evaluate_checkpoint(out / "checkpoint.pt", episodes=exp.val_episodes, split=cfg.val_split,
                                  seed=VALIDATION_SEED, per_episode=True)
        atomic_write_json(out / "val.json", val)
    _evaluate_best(exp, out, cfg.val_split)
    res = evaluate_checkpoint(out / "checkpoint.pt", episodes=exp.eval_episodes, split=exp.eval_split,
                              per_episode=True)
    res.update(task=task, method=method, init=init, seed=seed, train_wall_s_this_session=wall)
    atomic_write_json(done, res)
    return res


def _evaluate_best(exp: ExperimentConfig, out: Path, val_split: str) -> None:
    """keep_best's policy (best.pt) measured as the final one is: best_val.json (validation,
    what ship_policies selects on) and best_eval.json (the held-out test), where missing."""
    from .evaluate import evaluate_checkpoint

    if not (out / "best.pt").exists():
        return
    if exp.val_episodes > 0 and not (out / "best_val.json").exists():
        atomic_write_json(out / "best_val.json", evaluate_checkpoint(
            out / "best.pt", episodes=exp.val_episodes, split=val_split, seed=VALIDATION_SEED, per_episode=True))
    if not (out / "best_eval.json").exists():
        atomic_write_json(out / "best_eval.json", evaluate_checkpoint(
            out / "best.pt", episodes=exp.eval_episodes, split=exp.eval_split, per_episode=True))


def run_grid(exp: ExperimentConfig, runs: str | Path, backend: str = "local", address: str | None = None,
             progress: bool = True, shard: tuple[int, int] = (0, 1)) -> list[dict]:
    """Every trial of ``exp`` (finished ones are read back, not redone). ``shard`` (i, n) runs
    trials i, i + n, ... only, so that n processes or machines can share a grid (local backend)."""
    i, n = shard
    if not 0 <= i < n:
        raise ValueError(f"shard must be i/n with 0 <= i < n, got {i}/{n}")
    runs = Path(runs)
    runs.mkdir(parents=True, exist_ok=True)
    atomic_write_json(runs / f"experiment-{exp.name}.json", asdict(exp))
    if backend == "local":
        from tqdm import tqdm

        results = []
        for trial in tqdm(exp.trials()[i::n], desc=exp.name, unit="trial", disable=not progress):
            results.append(run_trial(exp, runs, *trial))
        return results
    if backend == "ray":
        from .ray_backend import run_grid_ray

        return run_grid_ray(exp, runs, address=address)
    raise ValueError(f"unknown backend {backend!r}; known: 'local', 'ray'")
