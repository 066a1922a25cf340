"""The actor of a camera policy fitted to its own estimate (issue 12, the state route):
``csac-arm adapt``.

An estimated-state policy (``rl.estimate``) is a state policy acting on the camera's
estimate of its task state. The estimate errs by about 2 cm near the handle, mostly as a
bias per episode, and the state policy never saw such an error: at that level it loses
what the camera drawer loses, in success and in energy (results/distill/README.md, "The
camera drawer's gap is its teacher's sensitivity to a centimetre"). Training the teacher by
RL under a synthetic target bias made it robust to that bias and useless on the real
estimate (which errs in more than the target), and CSAC fine-tuning on the estimate dips.

Here the actor learns by DAgger, supervised (Ross et al. 2011): the composite (the frozen
estimator, the actor being adapted) acts with a little noise; every step records the
actor's input as the camera gives it (the estimated task state beside the true
proprioception) and, as its label, the frozen teacher's action at the true state. Fitted by
squared error, the actor moves towards E[teacher's action | what the camera shows]: it can
undo the share of the estimate's error that the estimate itself predicts (a bias that
depends on the view), not the rest. It starts from the teacher's weights, and the
composite as it came is validated first (iteration -1), so the file written is never worse
on validation than the one given. Selection on validation episodes, never the test ids.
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
from .buffer import ObsAdapter
from .checkpoint import agent_from_state, git_commit, load_checkpoint, save_checkpoint, save_policy
from .config import VALIDATION_SEED, train_config_from_dict
from .dagger import record_iteration, regress
from .distill import TeacherLabelled, restore_streams
from .env_factory import make_env_for
from .estimate import estimator_from_state, read_estimated_policy_file, save_estimated_policy
from .rollout import AgentPolicy, evaluate, run_episode


@dataclass(frozen=True)
class AdaptConfig:
    """One adaptation run of an estimated-state policy's actor."""

    policy: str
    """The estimated-state policy file (``csac-arm distill --predict state``) whose actor is fitted."""
    seed: int = 0
    """Seed of everything in the run."""
    iterations: int = 6
    """DAgger iterations, each collecting ``episodes`` with the current composite acting."""
    episodes: int = 30
    """Episodes collected per iteration."""
    noise: float = 0.1
    """Std of the Gaussian noise on executed actions (coverage around the visited states)."""
    epochs: int = 10
    """Passes over the aggregated data after each iteration (at least ``min_updates``)."""
    min_updates: int = 500
    """Fewest gradient steps after each iteration."""
    batch_size: int = 256
    """Minibatch of the actor's regression."""
    lr: float = 3e-4
    """Learning rate (Adam) of the actor, which starts from the teacher's weights."""
    val_episodes: int = 30
    """Validation episodes (sampled objects, the camera run's validation split) per iteration."""
    anchor: bool = True
    """Also fit the teacher's own input (the true task state) of every visited step to the
    same label: the actor stays the teacher where the estimate is right, and learns to give
    the same action on both (robust to the error) rather than a new function of the estimate."""

    def __post_init__(self):
        if min(self.iterations, self.episodes, self.val_episodes, self.batch_size, self.min_updates) < 1:
            raise ValueError(f"need iterations, episodes, val_episodes, batch_size, min_updates >= 1, got {self}")
        if self.noise < 0 or self.lr <= 0 or self.epochs < 0:
            raise ValueError(f"need noise >= 0, lr > 0, epochs >= 0, got {self.noise}, {self.lr}, {self.epochs}")


class _Recorded(TeacherLabelled):
    """``TeacherLabelled`` (beta 0: the composite acts) that also keeps the teacher's own
    input, the true state, of every step (``AdaptConfig.anchor``)."""

    def __init__(self, *args):
        super().__init__(*args)
        self.true_inputs: list[np.ndarray] = []

    def act(self, obs) -> np.ndarray:
        a = super().act(obs)
        self.true_inputs.append(self.last_input)
        return a


def _mse(agent, x: np.ndarray, y: np.ndarray) -> float:
    """The mean squared error of ``agent``'s mean action against the labels ``y``."""
    with torch.no_grad():
        return float((agent.actor(torch.as_tensor(x), deterministic=True)[0] - torch.as_tensor(y)).pow(2).mean())


def _save(out: Path, camera, tcfg, actor, est, prov: dict) -> None:
    """policy.pt (an estimated-state file: the estimator, the adapted actor) and actor.pt."""
    save_policy(out / "actor.pt", tcfg, actor, prov)
    save_estimated_policy(out / "policy.pt", camera, est, str(out / "actor.pt"), prov)


def run_adapt(cfg: AdaptConfig, out: str | Path, progress: bool = True) -> dict:
    """Fit ``cfg.policy``'s actor to its camera estimate into ``out``: policy.pt (the best
    iteration on validation, an estimated-state file), actor.pt, progress.csv, adapt.json and
    checkpoint.pt, from which the same call resumes after its last finished iteration."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    state = read_estimated_policy_file(cfg.policy)
    camera = train_config_from_dict(state["config"], saved=True)
    tcfg, teacher = agent_from_state(state["teacher"], f"{cfg.policy}'s teacher")
    _, actor = agent_from_state(state["teacher"], f"{cfg.policy}'s teacher")  # the copy that learns
    est = estimator_from_state(state["estimator"])
    seed_everything(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    # the camera env seen as the state env, the frozen estimate as its task state
    run = replace(camera, estimator=str(cfg.policy), seed=cfg.seed, agent=tcfg.agent)
    env, val_env = make_env_for(run, run.train_split), make_env_for(run, run.val_split)
    adapt = ObsAdapter(env.observation_space)
    opt = torch.optim.Adam(actor.actor.parameters(), lr=cfg.lr)
    ckpt = out / "checkpoint.pt"
    prov = dict(method="adapt-actor", base_policy=str(cfg.policy), teacher_provenance=state["teacher"].get("provenance"))
    if ckpt.is_file():
        r = load_checkpoint(ckpt)
        same = lambda c: {k: v for k, v in c.items() if k != "iterations"}  # noqa: E731 (more iterations extend a run)
        if same(r["config"]) != same(asdict(cfg)):
            raise ValueError(f"{ckpt} is a run of another config ({r['config']}); use a new --out")
        actor.actor.load_state_dict(r["agent"]["actor"])
        commits = restore_streams(r, rng, opt, commit)
        x, y, xt, history, best = list(r["x"]), list(r["y"]), list(r["xt"]), r["history"], r["best"]
        t0 = time.perf_counter() - history[-1]["wall_s"]
    else:
        x, y, xt, history, commits, t0 = [], [], [], [], [commit], time.perf_counter()
        val = evaluate(AgentPolicy(actor, adapt), val_env, cfg.val_episodes, seed=VALIDATION_SEED)
        best = ((val["success_rate"], -val["energy"]), -1)
        history.append(dict(iteration=-1, samples=0, collect_success=float("nan"), mse=float("nan"),
                            wall_s=time.perf_counter() - t0, **{f"val_{k}": v for k, v in val.items()},
                            new_mse=float("nan"), teacher_mse=float("nan")))
        if progress:
            tqdm.write(f"as it came: validation success {val['success_rate']:.2f}, energy {val['energy']:.1f}")
        _save(out, camera, tcfg, actor, est, dict(prov, run=str(out), git_commit=commit, iteration=-1,
                                                   validation=val, note=f"{cfg.policy} as it came"))
    for it in range(len(history) - 1, cfg.iterations):
        # beta 0: the composite always acts; the teacher only labels, at the true state
        policy = _Recorded(teacher, tcfg, AgentPolicy(actor, adapt), 0.0, cfg.noise, rng)
        n_before = len(x)
        succ = [run_episode(env, policy, seed=int(rng.integers(2**31)),
                            on_step=lambda o, *_: x.append(adapt(o)[0])).success
                for _ in tqdm(range(cfg.episodes), desc=f"adapt {run.task} it{it}", unit="ep", disable=not progress)]
        y.extend(policy.labels)
        xt.extend(policy.true_inputs)
        xs, ys, xts = (np.stack(v).astype(np.float32) for v in (x, y, xt))
        # on the frames not yet fitted: the actor's error where it now drives, and the teacher's on the same
        new = dict(new_mse=_mse(actor, xs[n_before:], ys[n_before:]), teacher_mse=_mse(teacher, xs[n_before:], ys[n_before:]))
        fx, fy = (np.concatenate([xs, xts]), np.concatenate([ys, ys])) if cfg.anchor else (xs, ys)
        updates = max(cfg.min_updates, math.ceil(cfg.epochs * len(fx) / cfg.batch_size))
        mse = regress(actor, fx, fy, updates, cfg.batch_size, rng, opt)
        val = evaluate(AgentPolicy(actor, adapt), val_env, cfg.val_episodes, seed=VALIDATION_SEED)
        key = record_iteration(history, it, len(xs), succ, mse, val, t0, progress)
        history[-1].update(new)
        if progress:
            tqdm.write(f"  on the new frames before fitting: actor mse {new['new_mse']:.4f}, teacher {new['teacher_mse']:.4f}")
        if key > best[0]:
            best = (key, it)
            _save(out, camera, tcfg, actor, est, dict(prov, run=str(out), git_commit=commit, iteration=it,
                                                       validation=val, note=f"actor adapted to the camera's "
                                                       f"estimate, iteration {it} of {cfg.iterations}"))
        save_checkpoint(ckpt, dict(config=asdict(cfg), agent=dict(actor=actor.actor.state_dict()), opt=opt.state_dict(),
                                   rng=rng.bit_generator.state, torch_rng=torch.get_rng_state(), x=xs, y=ys, xt=xts,
                                   history=history, best=best, commits=commits))
        atomic_write_json(out / "adapt.json", dict(config=asdict(cfg), git_commit=commits[0], resumed_commits=commits[1:],
                                                   best_iteration=best[1], history=history))
    atomic_write_csv(out / "progress.csv", history)
    return dict(out=str(out), best_iteration=best[1], history=history)
