"""The training loop: collect, store (reward and cost), update, evaluate, checkpoint.

A run lives in one folder: ``config.json`` (resolved config + git commit),
``checkpoint.pt`` (networks, optimisers, alpha, lambda, the step, RNG states and,
optionally, the replay buffer; written atomically), ``progress.csv`` (one row per
episode and per evaluation), TensorBoard events in ``tb/``. Checkpoints are taken at
episode ends, with the env's generator state, so that re-running the same command
resumes the same run: an interrupted and resumed run gives the same numbers as an
uninterrupted one (tests/test_rl_train.py).

The pieces around the loop have their own modules: the config (``config``), the env
(``env_factory``), the run's files (``checkpoint``), the progress log (``run_log``), the
warm start (``bc``) and evaluation (``rollout``).
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import asdict
from pathlib import Path

import numpy as np
import torch
from tqdm import tqdm

from ..common.episodes import EpisodeStats
from ..common.seeding import seed_everything
from .agent import Agent, DivergenceError
from .bc import behaviour_cloning
from .buffer import ObsAdapter, ReplayBuffer
from .checkpoint import agent_dims, git_commit, load_checkpoint, save_checkpoint, save_policy, write_run_config
from .config import TrainConfig
from .demos import check_demos_fit, load_demos, mixed_batch
from .env_factory import make_env_for
from .rollout import env_horizon, evaluate_policy, to_env_action
from .run_log import RunLog
from .target_noise import TargetNoise


def _past(threshold: int, step: int, every: int) -> int:
    """The first of ``threshold``, ``threshold + every``, ... beyond ``step`` (unchanged if ``every`` is 0)."""
    if every <= 0 or threshold > step:
        return threshold
    return threshold + ((step - threshold) // every + 1) * every


class Trainer:
    def __init__(self, cfg: TrainConfig, out: str | Path, progress: bool = True):
        self.cfg, self.out, self.progress = cfg, Path(out), progress
        self.out.mkdir(parents=True, exist_ok=True)
        seed_everything(cfg.seed)
        self.envs = [make_env_for(cfg, cfg.train_split) for _ in range(cfg.num_envs)]
        self.eval_env = make_env_for(cfg, cfg.eval_split) if cfg.eval_every > 0 else None
        if cfg.target_noise > 0:  # the camera's error on the target, in training and in its own evaluations
            self.envs = [TargetNoise(e, cfg.target_noise, cfg.seed * 1000 + i) for i, e in enumerate(self.envs)]
            if self.eval_env is not None:
                self.eval_env = TargetNoise(self.eval_env, cfg.target_noise, self._eval_noise_seed)
        self.env = self.envs[0]
        self.adapt = ObsAdapter(self.env.observation_space)
        self.horizon = env_horizon(self.env)
        if cfg.agent.budget_unit == "horizon" and not self.horizon:
            raise ValueError(f"budget_unit 'horizon' needs an env with an episode length limit; {cfg.task} has none")
        act_dim = int(np.prod(self.env.action_space.shape))
        self.act_low, self.act_high = self.env.action_space.low, self.env.action_space.high
        self.agent = Agent(self.adapt.dim, act_dim, cfg.agent, self.adapt.points_shape, total_steps=cfg.steps)
        self.buffer = ReplayBuffer(cfg.buffer_size, self.adapt.dim, act_dim, self.adapt.points_shape)
        self.demos = None
        if cfg.demos:
            self.demos, meta = load_demos(cfg.demos, self.adapt.dim, act_dim)
            check_demos_fit(meta, self.env, cfg.demos)
        self.rng = np.random.default_rng(cfg.seed)
        self.step, self.episode = 0, 0
        self.log = RunLog(self.out)
        self._wall_before, self._t_start = 0.0, time.perf_counter()  # training wall-clock over sessions
        self.recent_costs: list[float] = []
        self.recent_det_costs: list[float] = []  # per-step costs of recent deterministic episodes
        self.env_episodes = [0] * cfg.num_envs  # episodes begun per env (which act deterministically)
        self._next_eval = cfg.eval_every
        self._next_ckpt = cfg.checkpoint_every
        self.best: list | None = None  # keep_best: [success, -energy, step] of best.pt
        self._resume()

    @property
    def rows(self) -> list[dict]:
        return self.log.rows

    @property
    def _eval_noise_seed(self) -> int:
        """Seed of the periodic evaluations' target biases (``TargetNoise``), the same each time."""
        return self.cfg.seed * 1000 + 999

    # ------------------------------------------------------------------ persistence
    @property
    def ckpt_path(self) -> Path:
        return self.out / "checkpoint.pt"

    def _resume(self) -> None:
        write_run_config(self.out, self.cfg)
        if not self.ckpt_path.exists():
            return
        state = load_checkpoint(self.ckpt_path, self.agent.device)
        self.agent.load_state_dict(state["agent"])
        self._cache_features()
        if state.get("buffer") is not None:
            self.buffer.load_state_dict(state["buffer"])
        self.step, self.episode, self.log.rows = state["step"], state["episode"], state["rows"]
        self._wall_before = state.get("wall_s", 0.0)
        self.recent_costs = state["recent_costs"]
        self.recent_det_costs = state.get("recent_det_costs", [])
        self.env_episodes = state.get("env_episodes", self.env_episodes)
        self._next_eval, self._next_ckpt = state["next_eval"], state["next_ckpt"]
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        self._env_rng_states = state.get("env_rngs") or [state["env_rng"]]  # env_rng: older checkpoints
        for e, st in zip(self.envs, state.get("noise_rngs") or []):  # TargetNoise's biases (none in older runs)
            e.rng.bit_generator.state = st
        self.best = state.get("best")

    def save(self) -> None:
        save_checkpoint(self.ckpt_path, dict(
            agent=self.agent.state_dict(), dims=agent_dims(self.agent),
            buffer=self.buffer.state_dict() if self.cfg.save_buffer else None,
            step=self.step, episode=self.episode, rows=self.rows, recent_costs=self.recent_costs, wall_s=self.wall_s,
            recent_det_costs=self.recent_det_costs, env_episodes=self.env_episodes,
            next_eval=self._next_eval, next_ckpt=self._next_ckpt, rng=self.rng.bit_generator.state, best=self.best,
            torch_rng=torch.get_rng_state(), env_rngs=[e.unwrapped.np_random.bit_generator.state for e in self.envs],
            noise_rngs=[e.rng.bit_generator.state for e in self.envs if isinstance(e, TargetNoise)],
            config=asdict(self.cfg)))
        self.log.write_csv()

    def _snapshot(self) -> None:
        """snapshot_every: keep this checkpoint (and best.pt as it is now) under the step's name,
        the first time the run passes a multiple (from the step, so a resumed run needs no state;
        a crash between save() and here loses that snapshot, not the run)."""
        every = self.cfg.snapshot_every
        if not every or self.step // every == (self.step - self.cfg.checkpoint_every) // every:
            return
        for name, src in (("checkpoint", self.ckpt_path), ("best", self.out / "best.pt")):
            if src.is_file():
                tmp = self.out / f".{name}-{self.step}.pt.tmp"
                shutil.copyfile(src, tmp)
                os.replace(tmp, self.out / f"{name}-{self.step}.pt")

    @property
    def wall_s(self) -> float:
        """Seconds this run has trained, summed over its sessions (BC and evaluation included)."""
        return self._wall_before + time.perf_counter() - self._t_start

    # ------------------------------------------------------------------ loop
    def _deterministic(self, i: int) -> bool:
        """Whether env i's current episode acts with the policy's mean action."""
        k = self.cfg.deterministic_every
        return k > 0 and self.env_episodes[i] % k == k - 1

    def _actions(self, flat: list[tuple]) -> np.ndarray:
        """Normalised actions (N, A) in [-1, 1] (what the buffer stores) for N adapted observations."""
        n = len(flat)
        if self.step < self.cfg.start_steps:
            return self.rng.uniform(-1.0, 1.0, size=(n,) + self.act_low.shape).astype(np.float32)
        def stack(rows) -> list:  # (vector, points, mask) of the given envs, batched
            return [None if flat[0][k] is None else np.stack([flat[j][k] for j in rows]) for k in range(3)]

        acts = self.agent.act_batch(*stack(range(n)))
        det = [i for i in range(n) if self._deterministic(i)]
        if det:  # the mean action for the envs in a deterministic episode, computed for them only
            acts[det] = self.agent.act_batch(*stack(det), deterministic=True)
        return acts

    def _warm_start(self) -> None:
        """Before step 0: the actor of ``init_policy``; then BC of the actor and critic-only
        updates on the demonstrations."""
        cfg = self.cfg
        if cfg.init_policy:
            state = load_checkpoint(cfg.init_policy, self.agent.device)
            try:
                self.agent.actor.load_state_dict(state["agent"]["actor"])
            except (KeyError, RuntimeError) as err:
                raise ValueError(f"init_policy {cfg.init_policy} does not fit this run's actor "
                                 f"(obs {self.adapt.dim}, hidden {cfg.agent.hidden}): {err}") from err
            if cfg.init_critics:
                if "critic" not in state["agent"]:
                    raise ValueError(f"init_critics: {cfg.init_policy} holds an actor only (a policy file); the "
                                     "critics are in the run's checkpoint.pt")
                try:
                    self.agent.load_values(state["agent"])
                except RuntimeError as err:
                    raise ValueError(f"init_critics: {cfg.init_policy}'s critics do not fit this run's "
                                     f"(method {cfg.agent.method}): {err}") from err
        if self.demos is None:
            return
        if cfg.bc_steps > 0:
            behaviour_cloning(self.agent, self.demos, cfg.bc_steps, cfg.batch_size, self.rng, lr=cfg.bc_lr)
        for _ in range(cfg.critic_warmup):
            self.agent.update(self.demos.sample(cfg.batch_size, self.rng, self.agent.device), 0, actor=False)

    def train(self, stop_after: int | None = None) -> dict:
        """Run to ``cfg.steps`` (resuming from the checkpoint if any). ``stop_after`` ends the
        process-like run abruptly at that step, without saving (an interruption, for tests).

        Every env steps once per iteration under one batched policy pass, then the updates for
        those steps run; episode ends are logged, evaluated and checkpointed before the ended
        envs reset, so that a checkpoint holds the generator state their next reset starts from."""
        cfg, n = self.cfg, self.cfg.num_envs
        self.log.open(self.step)
        if self.step == 0:
            self._warm_start()
        if self.step == 0 and self.eval_env is not None and self.log.last("eval") is None:
            self._evaluate()  # the starting point of the learning curve (after any warm start)
        if self.step == 0:
            obs = [e.reset(seed=cfg.seed + 1000 * i)[0] for i, e in enumerate(self.envs)]
        else:  # resume at the episode boundary the checkpoint was taken at
            for e, st in zip(self.envs, self._env_rng_states):
                e.unwrapped.np_random.bit_generator.state = st
            obs = [e.reset()[0] for e in self.envs]
        flat = [self.adapt(o) for o in obs]
        eps, last, updates, t_updates = [EpisodeStats() for _ in range(n)], {}, 0, 0.0
        bar = tqdm(total=cfg.steps, initial=self.step, desc=f"{cfg.agent.method} {cfg.task}" + (f" x{n}" if n > 1 else ""),
                   unit="step", disable=not self.progress)
        try:
            while self.step < cfg.steps:
                if stop_after is not None and self.step >= stop_after:
                    return dict(step=self.step, episodes=self.episode, rows=self.rows, interrupted=True)
                acts = self._actions(flat)
                ended = []
                for i, env in enumerate(self.envs):
                    nxt, reward, term, trunc, info = env.step(to_env_action(acts[i], self.act_low, self.act_high))
                    nxt_flat = self.adapt(nxt)
                    self.buffer.add(flat[i], acts[i], reward, float(info.get("cost", 0.0)), nxt_flat, term)
                    flat[i] = nxt_flat
                    self.step += 1
                    eps[i].add(reward, info)
                    if term or trunc:
                        ended.append(i)
                bar.update(n)
                if self.step >= cfg.update_after and self.buffer.size >= cfg.batch_size:
                    last, dt = self._update(cfg.updates_per_step * n)
                    self._cache_features()
                    t_updates += dt
                    updates += cfg.updates_per_step * n
                if ended:
                    for i in ended:
                        self._end_episode(eps[i], last, updates / max(t_updates, 1e-9), bar,
                                          deterministic=self._deterministic(i) and self.step > cfg.start_steps)
                        eps[i] = EpisodeStats()
                        self.env_episodes[i] += 1
                    if self.eval_env is not None and self.step >= self._next_eval:
                        self._evaluate()
                        self._next_eval += cfg.eval_every
                    if self.step >= self._next_ckpt:
                        self._next_ckpt += cfg.checkpoint_every  # before saving: a resumed run must not save again at once
                        self.save()
                        self._snapshot()
                    for i in ended:
                        flat[i] = self.adapt(self.envs[i].reset()[0])
            if self.eval_env is not None and (self.log.last("eval") or {}).get("step") != self.step:
                self._evaluate()  # the final evaluation, unless the last episode end just did it
            # both schedules past the final step, so that a run extended from this checkpoint
            # next evaluates and saves at the following multiples, not again at its first episode end
            self._next_eval = _past(self._next_eval, self.step, cfg.eval_every)
            self._next_ckpt = _past(self._next_ckpt, self.step, cfg.checkpoint_every)
            self.save()
        except DivergenceError as err:
            raise DivergenceError(f"{err} at step {self.step}; the last good checkpoint {self.ckpt_path} is intact") from err
        finally:
            bar.close()
            self.log.close()
        return dict(step=self.step, episodes=self.episode, rows=self.rows)

    def _update(self, n: int) -> tuple[dict, float]:
        """n gradient updates on mixed demo/online batches; (last metrics, seconds)."""
        cfg, last = self.cfg, {}
        t0 = time.perf_counter()
        n_demo = int(round(cfg.batch_size * cfg.demo_fraction)) if self.demos is not None else 0
        for _ in range(n):
            batch = mixed_batch(self.buffer, self.demos, cfg.batch_size, cfg.demo_fraction, self.rng, self.agent.device)
            last = self.agent.update(batch, self.step, actor=self.step >= cfg.actor_update_after, n_demo=n_demo)
        return last, time.perf_counter() - t0

    def _cache_features(self) -> None:
        """Once the agent froze its PointNet (AgentConfig.encoder_freeze_step), the replay
        buffer hands out stored features instead of clouds (SEER; demonstrations hold no clouds)."""
        if self.agent.encoder_frozen and self.buffer.encode is None:
            self.buffer.cache_features(self.agent.encode, self.agent.encoder.feature_dim)

    def _end_episode(self, ep: EpisodeStats, last: dict, ups: float, bar, deterministic: bool = False) -> None:
        self.episode += 1
        horizon_cost = ep.cost / self.horizon if self.horizon else float("nan")
        jc = horizon_cost if self.cfg.agent.budget_unit == "horizon" else ep.cost_per_step  # theta's units
        self.recent_costs = (self.recent_costs + [jc])[-20:]
        self.agent.episode_cost = float(np.mean(self.recent_costs))
        if deterministic:
            self.recent_det_costs = (self.recent_det_costs + [jc])[-5:]
            self.agent.deterministic_cost = float(np.mean(self.recent_det_costs))
        row = dict(kind="train", step=self.step, episode=self.episode, wall_s=self.wall_s, ret=ep.ret, ep_cost=ep.cost,
                   ep_cost_per_step=ep.cost_per_step, ep_cost_per_horizon_step=horizon_cost, ep_energy=ep.energy,
                   ep_work=ep.work, ep_len=ep.steps,
                   success=float(ep.success), deterministic=float(deterministic), lam=self.agent.lam,
                   theta=self.agent.budget(self.step),
                   alpha=self.agent.alpha, updates_per_s=ups,
                   **{k: v for k, v in last.items() if k.startswith("loss_") or k in ("cost_estimate", "q_reward")})
        self.log.add(row, "train")
        bar.set_postfix(ret=f"{ep.ret:.1f}", succ=int(ep.success), lam=f"{self.agent.lam:.3f}")

    def _evaluate(self) -> dict:
        res = self._measure(self.cfg.eval_episodes, self.cfg.eval_seed)
        row = dict(kind="eval", step=self.step, episode=self.episode, wall_s=self.wall_s,
                   **{f"eval_{k}": v for k, v in res.items()})
        if self.cfg.keep_best:
            self._keep_if_best(res, row)
        self.log.add(row, "eval")
        return res

    def _measure(self, episodes: int, seed: int) -> dict:
        if isinstance(self.eval_env, TargetNoise):  # the same biases every evaluation, as the same objects
            self.eval_env.reseed(self._eval_noise_seed + seed - self.cfg.eval_seed)
        return evaluate_policy(self.agent, self.eval_env, self.adapt, episodes, seed=seed)

    def _keep_if_best(self, res: dict, row: dict) -> None:
        """best.pt <- this policy if its score, [success, -energy], beats best.pt's. With
        confirm_episodes, a policy that passes on the periodic episodes is scored on those and
        the confirmation episodes together, and best.pt's score is always such a pooled one."""
        cfg = self.cfg
        key = [res["success_rate"], -res["energy"], self.step]
        if self.best is not None and key[:2] <= self.best[:2]:
            return
        measured = {k: v for k, v in res.items() if k != "episodes"}
        if cfg.confirm_episodes:
            conf = self._measure(cfg.confirm_episodes, cfg.confirm_seed)
            n, m = cfg.eval_episodes, cfg.confirm_episodes
            pooled = {k: (n * res[k] + m * conf[k]) / (n + m) for k in ("success_rate", "energy")}
            row.update(confirm_success_rate=conf["success_rate"], confirm_energy=conf["energy"],
                       pooled_success_rate=pooled["success_rate"], pooled_energy=pooled["energy"])
            key = [pooled["success_rate"], -pooled["energy"], self.step]
            measured.update(confirmation={k: v for k, v in conf.items() if k != "episodes"}, pooled=pooled)
            if self.best is not None and key[:2] <= self.best[:2]:
                return
        # (A crash before the next checkpoint loses self.best, not best.pt: the resumed
        # run compares against the checkpoint's older best and may overwrite it.)
        self.best = key
        row["best_step"] = self.step
        save_policy(self.out / "best.pt", cfg, self.agent, dict(
            run=str(self.out), git_commit=git_commit(), step=self.step, note="best periodic evaluation (keep_best)",
            validation=measured))
