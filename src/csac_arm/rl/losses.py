"""The losses of SAC and constrained SAC as small pure functions (paper Eqs. 21-25).

Shapes: batch B; ensembles of critics E along the first dimension.
"""

from __future__ import annotations

import torch


def reward_target(reward: torch.Tensor, done: torch.Tensor, next_q: torch.Tensor, next_logp: torch.Tensor,
                  alpha: float | torch.Tensor, gamma: float) -> torch.Tensor:
    """Eq. 21: y_r = r + gamma (1 - done) (min_i Q_r_tgt,i(s', a') - alpha log pi(a'|s')).

    reward, done, next_logp: (B,); next_q: (E, B) target twin values at (s', a')."""
    return reward + gamma * (1.0 - done) * (next_q.min(dim=0).values - alpha * next_logp)


def cost_target(cost: torch.Tensor, done: torch.Tensor, next_qc: torch.Tensor, gamma: float,
                pessimistic: bool = True) -> torch.Tensor:
    """Eq. 22: y_c = c + gamma (1 - done) Q_c_tgt(s', a'), no entropy term. With twin cost
    critics the larger (pessimistic, for a cost) or the mean is used."""
    q = next_qc.max(dim=0).values if pessimistic else next_qc.mean(dim=0)
    return cost + gamma * (1.0 - done) * q


def critic_loss(q: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Eqs. 23-24: mean squared Bellman residual, summed over the ensemble. q: (E, B), target: (B,)."""
    return ((q - target.unsqueeze(0)) ** 2).mean(dim=1).sum()


def actor_loss(logp: torch.Tensor, q: torch.Tensor, alpha: float | torch.Tensor,
               qc: torch.Tensor | None = None, lam: float = 0.0) -> torch.Tensor:
    """Eq. 25: E[alpha log pi(a|s) - Q_r(s, a) + lambda Q_c(s, a)].

    logp: (B,); q: (E, B) reward critics (their min is used); qc: (E, B) cost critics (their
    max, pessimistic) or None for plain SAC."""
    loss = alpha * logp - q.min(dim=0).values
    if qc is not None and lam != 0.0:
        loss = loss + lam * qc.max(dim=0).values
    return loss.mean()


def alpha_loss(log_alpha: torch.Tensor, logp: torch.Tensor, target_entropy: float) -> torch.Tensor:
    """SAC's temperature loss: -log_alpha E[log pi + target_entropy] (logp detached)."""
    return -(log_alpha * (logp.detach() + target_entropy)).mean()


def bc_loss(act: torch.Tensor, demo_act: torch.Tensor) -> torch.Tensor:
    """Behaviour cloning: mean squared distance of the policy's deterministic actions to the
    demonstrated ones. act, demo_act: (B, A)."""
    return ((act - demo_act) ** 2).sum(-1).mean()
