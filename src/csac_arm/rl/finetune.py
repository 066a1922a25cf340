"""CSAC fine-tuning of a camera policy on the state route (issue 12's route 1: "then CSAC
fine-tuning of the student under the same energy budget").

An estimated-state policy is a state policy acting on the camera's estimate of its task
state (``rl.estimate``). Its errors are the estimate's: a centimetre-noisy target makes
the teacher correct itself on the way, more steps and more energy than on the true state.
Here the teacher's own run continues (its actor, critics, temperature and multiplier;
``TrainConfig.init_critics``) with the estimate in place of the simulator's task state
(``TrainConfig.estimator``; the estimator is frozen), under the teacher's final budget
theta, so that the actor learns to act on what the camera gives it. The policy of the best
validation evaluation (step 0, the composite as it was, included) is written back as an
estimated-state policy file: the same estimator, the fine-tuned actor.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import torch

from .checkpoint import load_checkpoint
from .config import TrainConfig, train_config_from_dict
from .estimate import estimator_from_state, read_estimated_policy_file, save_estimated_policy
from .schedule import BudgetSchedule


def final_theta(cfg: TrainConfig) -> float:
    """The budget a run ends under (its schedule at its last step)."""
    a = cfg.agent
    return float(BudgetSchedule(a.budget, fractions=a.budget_in_fractions, total_steps=cfg.steps)(cfg.steps))


def finetune_config(policy: str | Path, checkpoint: str | Path, steps: int = 20_000, seed: int = 0,
                    theta: float | None = None, eval_every: int = 2_000, eval_episodes: int = 20,
                    update_after: int = 1_000, actor_update_after: int = 2_000) -> TrainConfig:
    """The run that fine-tunes ``policy`` (an estimated-state file) from its teacher's run
    ``checkpoint`` (RUN/checkpoint.pt, which holds the critics the policy file leaves out):
    the camera's observation config, the teacher's algorithm, constant budget ``theta``
    (default the teacher run's final one), model selection on validation objects."""
    state = read_estimated_policy_file(policy)
    camera = train_config_from_dict(state["config"], saved=True)
    teacher_state = load_checkpoint(checkpoint)
    teacher = train_config_from_dict(teacher_state["config"], saved=True)
    actor, mine = teacher_state["agent"]["actor"], state["teacher"]["agent"]["actor"]
    if actor.keys() != mine.keys() or any(not torch.equal(actor[k], mine[k]) for k in actor):
        raise ValueError(f"{checkpoint}'s actor is not the teacher in {policy}: fine-tune from the run that teacher "
                         f"came from ({state.get('provenance', {}).get('teacher', '?')})")
    if teacher.agent.method != "csac":
        raise ValueError(f"fine-tuning runs CSAC under the teacher's budget; {checkpoint} is a {teacher.agent.method!r} run")
    theta = final_theta(teacher) if theta is None else float(theta)
    if theta <= 0:
        raise ValueError(f"theta must be positive, got {theta}")
    agent = replace(teacher.agent, budget=((0, theta),), budget_in_fractions=False, compile=None)
    return replace(camera, estimator=str(policy), init_policy=str(checkpoint), init_critics=True, steps=steps,
                   seed=seed, start_steps=0, update_after=update_after, actor_update_after=actor_update_after,
                   eval_every=eval_every, eval_episodes=eval_episodes, eval_split=camera.val_split, keep_best=True,
                   buffer_size=max(steps, 1), demos=None, bc_steps=0, critic_warmup=0, deterministic_every=None,
                   agent=agent)


def compose(run: str | Path, policy: str | Path, out: str | Path) -> dict:
    """``out``: an estimated-state policy file with ``policy``'s estimator and the fine-tuning
    run's best validation policy (``run``/best.pt) as its teacher. Its provenance."""
    run = Path(run)
    best = run / "best.pt"
    if not best.is_file():
        raise FileNotFoundError(f"{best} not found: the fine-tuning run has not evaluated yet")
    state = read_estimated_policy_file(policy)
    chosen = torch.load(best, map_location="cpu", weights_only=False)["provenance"]
    prov = dict(run=str(run), method="finetune-state", base_policy=str(policy), teacher=str(best),
                step=chosen.get("step"), validation=chosen.get("validation"), git_commit=chosen.get("git_commit"),
                note=f"{policy} fine-tuned by CSAC on its camera estimate, best validation at step {chosen.get('step')}")
    camera = train_config_from_dict(state["config"], saved=True)
    save_estimated_policy(Path(out), camera, estimator_from_state(state["estimator"]), str(best), prov)
    return prov


def run_finetune(cfg: TrainConfig, out: str | Path, progress: bool = True) -> dict:
    """Train (resumable: re-run to continue) and write ``out``/policy.pt."""
    from .trainer import Trainer

    res = Trainer(cfg, out, progress=progress).train()
    res["policy"] = str(Path(out) / "policy.pt")
    res["chosen"] = compose(out, cfg.estimator, res["policy"])
    return res
