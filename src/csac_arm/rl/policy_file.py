"""Any policy file the product writes, as a Policy: an agent's actor (``save_policy``, a
trainer checkpoint, a run folder) or a teacher acting on a camera estimate of its state
(``rl.estimate``)."""

from __future__ import annotations

from pathlib import Path

import torch

from .checkpoint import load_agent
from .config import TrainConfig
from .rollout import AgentPolicy


def policy_kind(path: str | Path) -> str:
    """'estimated-state' or 'agent' (a folder is a run, whose checkpoint holds an agent)."""
    path = Path(path)
    if path.is_dir() or not path.is_file():
        return "agent"
    from .estimate import POLICY_KIND

    try:
        state = torch.load(path, map_location="cpu", weights_only=False)
    except Exception:  # not a torch file: load_agent says what is wrong with it
        return "agent"
    return POLICY_KIND if isinstance(state, dict) and state.get("kind") == POLICY_KIND else "agent"


def load_policy(path: str | Path, deterministic: bool = True) -> tuple[TrainConfig, object]:
    """(the config of the observation it reads, the Policy) of ``path``."""
    if policy_kind(path) == "agent":
        cfg, agent = load_agent(path)
        return cfg, AgentPolicy(agent, None, deterministic)
    if not deterministic:
        raise ValueError(f"{path} is a teacher acting on an estimate of its state: it has no stochastic policy to sample")
    from .estimate import load_estimated_policy

    return load_estimated_policy(path)
