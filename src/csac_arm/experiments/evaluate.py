"""`csac-arm evaluate`: the paper's metrics of a checkpoint on held-out objects.

Total energy per episode, steps to success (successful episodes), success rate, plus the
mechanical work (J) and the constraint cost, from the deterministic policy; one JSON file
and a printed table.
"""

from __future__ import annotations

from dataclasses import asdict, replace
from pathlib import Path

from ..rl.env_factory import make_env_for
from ..rl.policy_file import load_policy, policy_kind
from ..rl.rollout import evaluate
from .tables import PERCENT

COLUMNS = (("policy", "name", ""), ("success", "success_rate", PERCENT), ("steps to success", "steps_to_success", ".1f"),
           ("energy", "energy", ".1f"), ("work (J)", "work", ".1f"), ("cost / step", "cost_per_step", ".4f"))


def evaluate_checkpoint(checkpoint: str | Path, episodes: int = 50, split: str = "test", seed: int = 0,
                        per_episode: bool = False, deterministic: bool = True, objects: tuple[str, ...] = (),
                        perturb=None) -> dict:
    """The metrics of ``checkpoint`` over ``episodes`` held-out episodes (seeds seed...);
    ``objects`` (custom object files) replace the split's objects; ``perturb`` (a
    ``CameraPerturbation``) degrades a camera policy's frames."""
    if episodes <= 0:
        raise ValueError(f"episodes must be > 0, got {episodes}")
    cfg, policy = load_policy(checkpoint, deterministic)
    if objects:
        cfg = replace(cfg, objects=tuple(str(o) for o in objects))
    res = evaluate(policy, make_env_for(cfg, split, perturb=perturb), episodes, seed=seed, per_episode=per_episode)
    res.update(checkpoint=str(checkpoint), policy_kind=policy_kind(checkpoint), task=cfg.task, method=cfg.agent.method,
               obs=cfg.obs,
               control_mode=cfg.control_mode, train_steps=cfg.steps, split=split, eval_episodes=episodes,
               deterministic=deterministic, objects=list(cfg.objects),
               perturb=asdict(perturb) if perturb is not None else None)
    return res

