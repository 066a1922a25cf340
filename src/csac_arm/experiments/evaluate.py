"""`csac-arm evaluate`: the paper's metrics of a checkpoint on held-out objects.

Total energy per episode, steps to success (successful episodes), success rate, plus the
mechanical work (J) and the constraint cost, from the deterministic policy; one JSON file
and a printed table.
"""

from __future__ import annotations

from pathlib import Path

import torch

from ..rl.agent import Agent
from ..rl.buffer import ObsAdapter
from ..rl.trainer import evaluate_policy, make_env_for, train_config_from_dict


def load_agent(checkpoint: str | Path, device: str = "cpu"):
    """(TrainConfig, Agent) of a trainer checkpoint or a shipped policy file."""
    checkpoint = Path(checkpoint)
    if checkpoint.is_dir():
        checkpoint = checkpoint / "checkpoint.pt"
    if not checkpoint.is_file():
        raise FileNotFoundError(f"checkpoint {checkpoint} not found")
    try:
        state = torch.load(checkpoint, map_location=device, weights_only=False)
        cfg = train_config_from_dict(state["config"])
    except Exception as err:
        raise ValueError(f"checkpoint {checkpoint} is corrupt or not a csac-arm checkpoint ({err})") from err
    env = make_env_for(cfg, "train")
    adapt = ObsAdapter(env.observation_space)
    agent = Agent(adapt.dim, int(env.action_space.shape[0]), cfg.agent, adapt.points_shape, total_steps=cfg.steps)
    agent_state = state["agent"]
    if "critic" in agent_state:
        agent.load_state_dict(agent_state)
    else:  # a shipped policy: actor (and encoder) only
        agent.actor.load_state_dict(agent_state["actor"])
        if agent.encoder is not None:
            agent.encoder.load_state_dict(agent_state["encoder"])
    return cfg, agent


def evaluate_checkpoint(checkpoint: str | Path, episodes: int = 50, split: str = "test", seed: int = 0,
                        per_episode: bool = False, deterministic: bool = True) -> dict:
    """The metrics of ``checkpoint`` over ``episodes`` held-out episodes (seeds seed...)."""
    if episodes <= 0:
        raise ValueError(f"episodes must be > 0, got {episodes}")
    cfg, agent = load_agent(checkpoint)
    env = make_env_for(cfg, split)
    res = evaluate_policy(agent, env, ObsAdapter(env.observation_space), episodes, seed=seed, per_episode=per_episode,
                          deterministic=deterministic)
    res.update(checkpoint=str(checkpoint), task=cfg.task, method=cfg.agent.method, obs=cfg.obs,
               control_mode=cfg.control_mode, train_steps=cfg.steps, split=split, eval_episodes=episodes,
               deterministic=deterministic)
    return res


def format_table(rows: list[dict]) -> str:
    head = "| policy | success | steps to success | energy | work (J) | cost / step |\n|---|---|---|---|---|---|"
    lines = [head]
    for r in rows:
        lines.append(f"| {r.get('name', r.get('method'))} | {100 * r['success_rate']:.0f} % | {r['steps_to_success']:.1f} | "
                     f"{r['energy']:.1f} | {r['work']:.1f} | {r['cost_per_step']:.4f} |")
    return "\n".join(lines)
