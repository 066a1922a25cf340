"""Behaviour cloning: the actor's warm start on demonstrations."""

from __future__ import annotations

import torch

from .agent import Agent
from .buffer import ReplayBuffer


def behaviour_cloning(agent: Agent, demos: ReplayBuffer, steps: int, batch_size: int, rng,
                      lr: float = 4e-4) -> float:
    """Maximise the actor's likelihood of the demonstrated actions (its spread as well as its
    mean) for ``steps`` minibatches, with an optimiser of its own. Returns the last
    minibatch's negative log-likelihood."""
    opt = torch.optim.Adam(agent.actor.parameters(), lr=lr)
    loss = torch.zeros(())
    for _ in range(steps):
        b = demos.sample(batch_size, rng, agent.device)
        loss = -agent.actor.log_prob(b.obs, b.act).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return float(loss.detach())
