"""The training loop: collect, store (reward and cost), update, evaluate, checkpoint.

A run lives in one folder: ``config.json`` (resolved config + git commit),
``checkpoint.pt`` (networks, optimisers, alpha, lambda, the step, RNG states and,
optionally, the replay buffer; written atomically), ``progress.csv`` (one row per
episode and per evaluation), TensorBoard events in ``tb/``. Checkpoints are taken at
episode ends, with the env's generator state, so that re-running the same command
resumes the same run: an interrupted and resumed run gives the same numbers as an
uninterrupted one (tests/test_rl_train.py).
"""

from __future__ import annotations

import csv
import io
import json
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..common.io import atomic_write_bytes, atomic_write_json
from ..common.seeding import seed_everything
from .agent import Agent, AgentConfig, DivergenceError
from .buffer import ObsAdapter, ReplayBuffer
from .demos import load_demos, mixed_batch

OBS_KINDS = ("state", "points-gt", "points", "points-gt-frozen", "points-frozen")


@dataclass(frozen=True)
class TrainConfig:
    """One training run."""

    task: str = "open-door"
    """Task short name ('open-door', 'open-drawer', 'turn-valve') or a Gymnasium id."""
    obs: str = "state"
    """'state' (privileged), 'points-gt' (part points from ground-truth masks), 'points'
    (learned segmenter with uncertainty); '-frozen' variants feed the pretrained PointNet
    feature instead of the points (the replay stores 128 numbers, not the cloud)."""
    control_mode: str = "joint_delta"
    """'joint_delta' (the paper's) or 'ee_delta'."""
    steps: int = 100_000
    """Environment steps."""
    seed: int = 0
    """Seed of everything in the run."""
    start_steps: int = 2_000
    """Uniform random actions before the policy acts."""
    update_after: int = 1_000
    """Environment steps before the first update."""
    updates_per_step: int = 1
    """Gradient updates per environment step (update-to-data ratio)."""
    num_envs: int = 1
    """Environments collected from at once (one batched policy pass per step of all of them;
    updates stay updates_per_step per env step). With more than 1, a resumed run restarts the
    episodes that were in progress at the checkpoint (1: exact resume)."""
    batch_size: int = 256
    """Minibatch size."""
    buffer_size: int = 100_000
    """Replay capacity (transitions)."""
    eval_every: int = 10_000
    """Evaluate on held-out objects every this many steps (at the next episode end); 0: never."""
    eval_episodes: int = 10
    """Episodes per evaluation."""
    train_split: str = "train"
    """Object split of the training env: 'train' (the 4 fixed training instances per task) or
    'sample' (a fresh procedural instance every episode, never a held-out id)."""
    eval_split: str = "test"
    """Object split of the evaluation env."""
    checkpoint_every: int = 5_000
    """Checkpoint at the first episode end after every this many steps."""
    save_buffer: bool = True
    """Keep the replay buffer in the checkpoint (exact resume; larger file)."""
    demos: str | None = None
    """Demonstration file (`csac-arm demos`): minibatches are drawn demo_fraction from it."""
    demo_fraction: float = 0.5
    """Share of each minibatch drawn from the demonstrations (symmetric sampling: 0.5)."""
    bc_steps: int = 0
    """Behaviour-cloning warm start of the actor on the demonstrations (gradient steps,
    maximum likelihood: the policy's spread is fitted as well as its mean)."""
    bc_lr: float = 4e-4
    """Learning rate of the BC warm start (its own: a run may give the RL actor a smaller one)."""
    critic_warmup: int = 0
    """After the BC warm start, critic-only updates on demonstration batches (the actor,
    temperature and multiplier held), so that the first actor updates follow a critic
    that already values the cloned policy instead of a random one."""
    agent: AgentConfig = field(default_factory=AgentConfig)
    """The algorithm."""

    def __post_init__(self):
        if self.train_split not in ("train", "sample"):
            raise ValueError(f"train_split must be 'train' or 'sample' (never the held-out 'test'), got {self.train_split!r}")
        if self.obs not in OBS_KINDS:
            raise ValueError(f"unknown obs {self.obs!r}; known: {OBS_KINDS}")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be >= 1, got {self.num_envs}")
        if self.steps <= 0 or self.batch_size <= 0 or self.updates_per_step < 0:
            raise ValueError(f"need steps > 0, batch_size > 0, updates_per_step >= 0, got {self}")
        if not 0 <= self.demo_fraction < 1 or self.bc_steps < 0 or self.critic_warmup < 0:
            raise ValueError(f"need 0 <= demo_fraction < 1, bc_steps >= 0 and critic_warmup >= 0, got "
                             f"{self.demo_fraction}, {self.bc_steps}, {self.critic_warmup}")
        if (self.bc_steps or self.critic_warmup) and not self.demos:
            raise ValueError("bc_steps and critic_warmup need a demonstration file (demos)")


def train_config_from_dict(d: dict) -> TrainConfig:
    """The TrainConfig a run saved (``asdict`` form, lists back to tuples)."""
    d = dict(d)
    agent = dict(d.pop("agent", {}))
    for k in ("hidden", "pid_gains"):
        if k in agent:
            agent[k] = tuple(agent[k])
    if "budget" in agent:
        agent["budget"] = tuple(tuple(p) for p in agent["budget"])
    return TrainConfig(agent=AgentConfig(**agent), **d)


def make_env_for(cfg: TrainConfig, split: str = "train"):
    """The env a run trains (or evaluates) on, observation pipeline included."""
    import gymnasium as gym

    from ..envs import make_env

    frozen = cfg.obs.endswith("-frozen")
    kind = cfg.obs.removesuffix("-frozen")
    obs_mode = "state" if kind == "state" else "rgbd"
    if cfg.task.startswith("csac_arm/"):
        env = gym.make(cfg.task, obs_mode=obs_mode, control_mode=cfg.control_mode, split=split).unwrapped
    elif "/" in cfg.task or cfg.task.endswith("-v1"):
        return gym.make(cfg.task)
    else:
        env = make_env(cfg.task, obs_mode=obs_mode, control_mode=cfg.control_mode, split=split)
    if kind == "state":
        return env
    from ..perception.wrapper import PartPointCloudWrapper

    encoder = None
    if frozen:
        from ..perception.pretrain import load_encoder

        encoder = load_encoder()
    return PartPointCloudWrapper(env, seg_source="gt" if kind == "points-gt" else "learned", encoder=encoder,
                                 seed=cfg.seed)


def git_commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


class Trainer:
    def __init__(self, cfg: TrainConfig, out: str | Path, progress: bool = True):
        self.cfg, self.out, self.progress = cfg, Path(out), progress
        self.out.mkdir(parents=True, exist_ok=True)
        seed_everything(cfg.seed)
        self.env = make_env_for(cfg, cfg.train_split)
        self.envs = [self.env] + [make_env_for(cfg, cfg.train_split) for _ in range(cfg.num_envs - 1)]
        self.eval_env = make_env_for(cfg, cfg.eval_split) if cfg.eval_every > 0 else None
        self.adapt = ObsAdapter(self.env.observation_space)
        act_dim = int(np.prod(self.env.action_space.shape))
        self.act_low, self.act_high = self.env.action_space.low, self.env.action_space.high
        self.agent = Agent(self.adapt.dim, act_dim, cfg.agent, self.adapt.points_shape, total_steps=cfg.steps)
        self.buffer = ReplayBuffer(cfg.buffer_size, self.adapt.dim, act_dim, self.adapt.points_shape)
        self.demos = None
        if cfg.demos:
            self.demos, meta = load_demos(cfg.demos, self.adapt.dim, act_dim)
            beta = getattr(self.env.unwrapped, "cfg", None) and self.env.unwrapped.cfg.energy_beta
            if beta is not None and meta.get("energy_beta", beta) != beta:
                raise ValueError(f"demonstrations {cfg.demos} carry costs at energy_beta {meta['energy_beta']}, "
                                 f"the run's env uses {beta}: re-make them with `csac-arm demos`")
        self.rng = np.random.default_rng(cfg.seed)
        self.step, self.episode, self.rows = 0, 0, []
        self._wall_before, self._t_start = 0.0, time.perf_counter()  # training wall-clock over sessions
        self.recent_costs: list[float] = []
        self._next_eval = cfg.eval_every
        self._next_ckpt = cfg.checkpoint_every
        self._resume()

    # ------------------------------------------------------------------ persistence
    @property
    def ckpt_path(self) -> Path:
        return self.out / "checkpoint.pt"

    def _resume(self) -> None:
        cfg_path = self.out / "config.json"
        if cfg_path.exists():
            saved = json.loads(cfg_path.read_text())["config"]
            if saved != json.loads(json.dumps(asdict(self.cfg))):
                raise ValueError(f"{self.out} holds a run with another config; use another --out "
                                 f"(saved: {saved})")
        atomic_write_json(cfg_path, dict(config=asdict(self.cfg), git_commit=git_commit()))
        if not self.ckpt_path.exists():
            return
        try:
            state = torch.load(self.ckpt_path, map_location=self.agent.device, weights_only=False)
        except Exception as err:
            raise ValueError(f"checkpoint {self.ckpt_path} is corrupt ({err}); delete it to start over") from err
        self.agent.load_state_dict(state["agent"])
        if state.get("buffer") is not None:
            self.buffer.load_state_dict(state["buffer"])
        self.step, self.episode, self.rows = state["step"], state["episode"], state["rows"]
        self._wall_before = state.get("wall_s", 0.0)
        self.recent_costs = state["recent_costs"]
        self._next_eval, self._next_ckpt = state["next_eval"], state["next_ckpt"]
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self._env_rng_states = state.get("env_rngs") or [state["env_rng"]]  # env_rng: older checkpoints

    def save(self) -> None:
        state = dict(agent=self.agent.state_dict(), buffer=self.buffer.state_dict() if self.cfg.save_buffer else None,
                     step=self.step, episode=self.episode, rows=self.rows, recent_costs=self.recent_costs,
                     wall_s=self.wall_s,
                     next_eval=self._next_eval, next_ckpt=self._next_ckpt, rng=self.rng.bit_generator.state,
                     torch_rng=torch.get_rng_state(),
                     env_rngs=[e.unwrapped.np_random.bit_generator.state for e in self.envs],
                     config=asdict(self.cfg))
        buf = io.BytesIO()
        torch.save(state, buf)
        atomic_write_bytes(self.ckpt_path, buf.getvalue())
        self._write_csv()

    @property
    def wall_s(self) -> float:
        """Seconds this run has trained, summed over its sessions (BC and evaluation included)."""
        return self._wall_before + time.perf_counter() - self._t_start

    def _write_csv(self) -> None:
        if not self.rows:
            return
        keys = sorted({k for r in self.rows for k in r}, key=lambda k: (k not in ("kind", "step", "episode", "wall_s"), k))
        buf = io.StringIO()
        w = csv.DictWriter(buf, fieldnames=keys)
        w.writeheader()
        w.writerows(self.rows)
        atomic_write_bytes(self.out / "progress.csv", buf.getvalue().encode())

    # ------------------------------------------------------------------ loop
    def _actions(self, flat: list[tuple]) -> np.ndarray:
        """Normalised actions (N, A) in [-1, 1] (what the buffer stores) for N adapted observations."""
        n = len(flat)
        if self.step < self.cfg.start_steps:
            return self.rng.uniform(-1.0, 1.0, size=(n,) + self.act_low.shape).astype(np.float32)
        stack = lambda i: None if flat[0][i] is None else np.stack([f[i] for f in flat])  # noqa: E731
        return self.agent.act_batch(stack(0), stack(1), stack(2))

    def train(self, stop_after: int | None = None) -> dict:
        """Run to ``cfg.steps`` (resuming from the checkpoint if any). ``stop_after`` ends the
        process-like run abruptly at that step, without saving (an interruption, for tests).

        Every env steps once per iteration under one batched policy pass, then the updates for
        those steps run; episode ends are logged, evaluated and checkpointed before the ended
        envs reset, so that a checkpoint holds the generator state their next reset starts from."""
        cfg, n = self.cfg, self.cfg.num_envs
        from torch.utils.tensorboard import SummaryWriter

        tb = SummaryWriter(self.out / "tb", purge_step=self.step)
        if self.step == 0 and self.demos is not None:
            if cfg.bc_steps > 0:
                behaviour_cloning(self.agent, self.demos, cfg.bc_steps, cfg.batch_size, self.rng, lr=cfg.bc_lr)
            for _ in range(cfg.critic_warmup):
                self.agent.update(self.demos.sample(cfg.batch_size, self.rng, self.agent.device), 0, actor=False)
        if self.step == 0 and self.eval_env is not None and not any(r["kind"] == "eval" for r in self.rows):
            self._evaluate(tb)  # the starting point of the learning curve (after any warm start)
        if self.step == 0:
            obs = [e.reset(seed=cfg.seed + 1000 * i)[0] for i, e in enumerate(self.envs)]
        else:  # resume at the episode boundary the checkpoint was taken at
            for e, st in zip(self.envs, self._env_rng_states):
                e.unwrapped.np_random.bit_generator.state = st
            obs = [e.reset()[0] for e in self.envs]
        flat = [self.adapt(o) for o in obs]
        new_ep = lambda: dict(ret=0.0, cost=0.0, energy=0.0, power=0.0, len=0, success=False)  # noqa: E731
        eps, last, updates, t_updates = [new_ep() for _ in range(n)], {}, 0, 0.0
        bar = tqdm(total=cfg.steps, initial=self.step, desc=f"{cfg.agent.method} {cfg.task}" + (f" x{n}" if n > 1 else ""),
                   unit="step", disable=not self.progress)
        try:
            while self.step < cfg.steps:
                if stop_after is not None and self.step >= stop_after:
                    bar.close()
                    tb.close()
                    return dict(step=self.step, episodes=self.episode, rows=self.rows, interrupted=True)
                acts = self._actions(flat)
                ended = []
                for i, env in enumerate(self.envs):
                    nxt, reward, term, trunc, info = env.step(to_env_action(acts[i], self.act_low, self.act_high))
                    cost = float(info.get("cost", 0.0))
                    nxt_flat = self.adapt(nxt)
                    self.buffer.add(flat[i], acts[i], reward, cost, nxt_flat, term)
                    flat[i] = nxt_flat
                    self.step += 1
                    ep = eps[i]
                    ep["ret"] += reward
                    ep["cost"] += cost
                    ep["energy"] += float(info.get("energy", 0.0))
                    ep["power"] += float(info.get("power", 0.0))
                    ep["len"] += 1
                    ep["success"] = ep["success"] or bool(info.get("success", False))
                    if term or trunc:
                        ended.append(i)
                bar.update(n)
                if self.step >= cfg.update_after and self.buffer.size >= cfg.batch_size:
                    last, dt = self._update(cfg.updates_per_step * n)
                    t_updates += dt
                    updates += cfg.updates_per_step * n
                if ended:
                    for i in ended:
                        self._end_episode(eps[i], last, updates / max(t_updates, 1e-9), tb, bar)
                        eps[i] = new_ep()
                    if self.eval_env is not None and self.step >= self._next_eval:
                        self._evaluate(tb)
                        self._next_eval += cfg.eval_every
                    if self.step >= self._next_ckpt:
                        self.save()
                        self._next_ckpt += cfg.checkpoint_every
                    for i in ended:
                        flat[i] = self.adapt(self.envs[i].reset()[0])
        except DivergenceError as err:
            bar.close()
            tb.close()
            raise DivergenceError(f"{err} at step {self.step}; the last good checkpoint {self.ckpt_path} is intact")
        bar.close()
        self._final_evaluation(tb)
        self.save()
        tb.close()
        return dict(step=self.step, episodes=self.episode, rows=self.rows)

    def _update(self, n: int) -> tuple[dict, float]:
        """n gradient updates on mixed demo/online batches; (last metrics, seconds)."""
        cfg, last = self.cfg, {}
        t0 = time.perf_counter()
        n_demo = int(round(cfg.batch_size * cfg.demo_fraction)) if self.demos is not None else 0
        for _ in range(n):
            batch = mixed_batch(self.buffer, self.demos, cfg.batch_size, cfg.demo_fraction, self.rng, self.agent.device)
            last = self.agent.update(batch, self.step, n_demo=n_demo)
        return last, time.perf_counter() - t0

    def _end_episode(self, ep: dict, last: dict, ups: float, tb, bar) -> None:
        self.episode += 1
        per_step = ep["cost"] / max(ep["len"], 1)
        self.recent_costs = (self.recent_costs + [per_step])[-20:]
        self.agent.episode_cost = float(np.mean(self.recent_costs))
        row = dict(kind="train", step=self.step, episode=self.episode, wall_s=self.wall_s, ret=ep["ret"], ep_cost=ep["cost"],
                   ep_cost_per_step=per_step, ep_energy=ep["energy"], ep_power=ep["power"], ep_len=ep["len"],
                   success=float(ep["success"]), lam=self.agent.lam, theta=self.agent.budget(self.step),
                   alpha=self.agent.alpha, updates_per_s=ups,
                   **{k: v for k, v in last.items() if k.startswith("loss_") or k in ("cost_estimate", "q_reward")})
        self.rows.append(row)
        for k, v in row.items():
            if k not in ("kind", "step", "episode") and isinstance(v, float) and np.isfinite(v):
                tb.add_scalar(f"train/{k}", v, self.step)
        bar.set_postfix(ret=f"{ep['ret']:.1f}", succ=int(ep["success"]), lam=f"{self.agent.lam:.3f}")

    def _final_evaluation(self, tb) -> None:
        """Evaluate at the end unless the last episode end already did, at this very step."""
        last = next((r for r in reversed(self.rows) if r["kind"] == "eval"), None)
        if self.eval_env is not None and (last is None or last["step"] != self.step):
            self._evaluate(tb)

    def _evaluate(self, tb) -> dict:
        res = evaluate_policy(self.agent, self.eval_env, self.adapt, self.cfg.eval_episodes,
                              seed=10_000 + self.step)
        row = dict(kind="eval", step=self.step, episode=self.episode, wall_s=self.wall_s, **{f"eval_{k}": v for k, v in res.items()})
        self.rows.append(row)
        for k, v in res.items():
            if np.isfinite(v):
                tb.add_scalar(f"eval/{k}", v, self.step)
        return res


def behaviour_cloning(agent: Agent, demos: ReplayBuffer, steps: int, batch_size: int, rng,
                      lr: float = 4e-4) -> float:
    """Warm start: maximise the actor's likelihood of the demonstrated actions. Returns the
    last minibatch's negative log-likelihood."""
    opt = torch.optim.Adam(agent.actor.parameters(), lr=lr)
    loss = torch.zeros(())
    for _ in range(steps):
        b = demos.sample(batch_size, rng, agent.device)
        loss = -agent.actor.log_prob(b.obs, b.act).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return float(loss.detach())


def to_env_action(a: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """[-1, 1] -> the env's action box (identity for the task envs)."""
    return (low + (np.asarray(a) + 1.0) * 0.5 * (high - low)).astype(np.float32)


def evaluate_policy(agent: Agent, env, adapt: ObsAdapter, episodes: int, seed: int = 0,
                    per_episode: bool = False, deterministic: bool = True, on_step=None) -> dict:
    """Deterministic-policy metrics over ``episodes`` (seeds seed, seed + 1, ...): success rate,
    mean return, total energy (sum over steps of mean ||qdot||^2), mechanical work (J) and
    constraint cost per episode, steps to success (successful episodes). ``per_episode`` adds
    the lists under 'episodes'; ``deterministic=False`` samples the policy's actions instead
    of taking their mean; ``on_step(episode, obs)`` is called after every step (videos)."""
    eps = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        ep = dict(ret=0.0, energy=0.0, work=0.0, cost=0.0, steps=0, success=False, steps_to_success=None)
        for t in range(10_000):
            vec, pts, mask = adapt(obs)
            a = agent.act(vec, pts, mask, deterministic=deterministic)
            obs, r, term, trunc, info = env.step(to_env_action(a, env.action_space.low, env.action_space.high))
            ep["ret"] += float(r)
            ep["energy"] += float(info.get("energy", 0.0))
            ep["work"] += float(info.get("power", 0.0))
            ep["cost"] += float(info.get("cost", 0.0))
            ep["steps"] = t + 1
            if on_step is not None:
                on_step(k, obs)
            if info.get("success") and ep["steps_to_success"] is None:
                ep["steps_to_success"], ep["success"] = t + 1, True
            if term or trunc:
                break
        eps.append(ep)
    succ = [e["steps_to_success"] for e in eps if e["success"]]
    mean = lambda k: float(np.mean([e[k] for e in eps]))  # noqa: E731
    out = dict(success_rate=mean("success"), ret=mean("ret"), energy=mean("energy"), work=mean("work"),
               cost=mean("cost"), cost_per_step=float(sum(e["cost"] for e in eps) / max(sum(e["steps"] for e in eps), 1)),
               steps_to_success=float(np.mean(succ)) if succ else float("nan"))
    if per_episode:
        out["episodes"] = eps
    return out
