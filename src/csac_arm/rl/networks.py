"""Actor and critics (paper Table 2): 2 x 256 MLPs with ReLU and layer normalisation.

The critics are one batched ensemble: every member's layer is a slice of one weight
tensor and the ensemble runs as one batched matrix product per layer, so the twin
reward critics and the twin cost critics of constrained SAC cost one forward pass.
"""

from __future__ import annotations

import math
from itertools import islice

import torch
import torch.nn.functional as F
from torch import nn

LOG_STD_MIN, LOG_STD_MAX = -5.0, 2.0


def fp32_head(layer: nn.Module, h: torch.Tensor) -> torch.Tensor:
    """An output layer in float32 even inside a bfloat16 autocast region: Q-values of a few
    hundred and the policy's mean and log-std (whose exp, softplus and sums make log pi)
    need more than bfloat16's 8 mantissa bits; the hidden layers, where the FLOPs are, do not."""
    with torch.autocast(h.device.type, enabled=False):
        return layer(h.float())


class EnsembleLinear(nn.Module):
    """E independent linear layers: x (E, B, in) -> (E, B, out)."""

    def __init__(self, members: int, fan_in: int, fan_out: int):
        super().__init__()
        bound = 1.0 / math.sqrt(fan_in)  # nn.Linear's default initialisation, per member
        self.weight = nn.Parameter(torch.empty(members, fan_in, fan_out).uniform_(-bound, bound))
        self.bias = nn.Parameter(torch.empty(members, 1, fan_out).uniform_(-bound, bound))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class EnsembleLayerNorm(nn.Module):
    """Layer normalisation of each member's features, without an affine: the next layer's
    weights absorb any scale and shift, and two elementwise ops per layer are saved."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return F.layer_norm(x, x.shape[-1:])


class SharedInputEnsembleLinear(EnsembleLinear):
    """The first layer: every member sees the same input, so one (B, in) x (in, E * out)
    matrix product replaces the batched product over E copies of the input."""

    def forward(self, x: torch.Tensor) -> torch.Tensor:  # x: (B, in) -> (E, B, out)
        e, d_in, d_out = self.weight.shape
        w = self.weight.permute(1, 0, 2).reshape(d_in, e * d_out)
        return (x @ w).view(x.shape[0], e, d_out).transpose(0, 1) + self.bias

    def forward_split(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """The layer on [obs, act_e] where every member e reads the same obs (B, D) but its own
        action act (E, B, A): the obs rows of the weight as one shared product, the action
        rows as a batched one. Equal to forward(cat[obs, act_e]) per member, to rounding."""
        e, _, d_out = self.weight.shape
        d_obs = obs.shape[-1]
        w_obs = self.weight[:, :d_obs].permute(1, 0, 2).reshape(d_obs, e * d_out)
        shared = (obs @ w_obs).view(obs.shape[0], e, d_out).transpose(0, 1)
        return torch.baddbmm(self.bias, act, self.weight[:, d_obs:]) + shared


class EnsembleCritic(nn.Module):
    """Q-ensemble: (obs (B, D), act (B, A)) -> (E, B)."""

    def __init__(self, obs_dim: int, act_dim: int, members: int, hidden=(256, 256), layer_norm: bool = True):
        super().__init__()
        layers, d = [], obs_dim + act_dim
        for i, h in enumerate(hidden):
            layers += [(SharedInputEnsembleLinear if i == 0 else EnsembleLinear)(members, d, h)]
            if layer_norm:
                layers += [EnsembleLayerNorm()]
            layers += [nn.ReLU()]
            d = h
        layers += [EnsembleLinear(members, d, 1)]
        self.net = nn.Sequential(*layers)
        self.members = members

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """Q (E, B) of one action per row (act (B, A)), or of an action per member and row
        (act (E, B, A)): constrained SAC's reward members read a' ~ pi, its cost members mu's
        action under cost_action 'mean', in one pass instead of two."""
        layers = islice(self.net, len(self.net) - 1)  # not net[:-1], a new Sequential per call
        first = next(layers)
        x = first(torch.cat([obs, act], dim=-1)) if act.dim() == 2 else first.forward_split(obs, act)
        for layer in layers:
            x = layer(x)
        return fp32_head(self.net[-1], x).squeeze(-1)


def mlp(d_in: int, hidden=(256, 256), layer_norm: bool = True) -> nn.Sequential:
    layers = []
    for h in hidden:
        layers += [nn.Linear(d_in, h)] + ([nn.LayerNorm(h)] if layer_norm else []) + [nn.ReLU()]
        d_in = h
    return nn.Sequential(*layers)


class Actor(nn.Module):
    """Tanh-squashed Gaussian policy: obs (B, D) -> action (B, A) in [-1, 1] and log pi (B,)."""

    def __init__(self, obs_dim: int, act_dim: int, hidden=(256, 256), layer_norm: bool = True):
        super().__init__()
        self.body = mlp(obs_dim, hidden, layer_norm)
        self.mean = nn.Linear(hidden[-1], act_dim)
        self.log_std = nn.Linear(hidden[-1], act_dim)

    def forward(self, obs: torch.Tensor, deterministic: bool = False) -> tuple[torch.Tensor, torch.Tensor]:
        a, logp, _ = self._act(obs, deterministic)
        return a, logp

    def sample_with_mean(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """A sampled action, its log pi, and the mean action, from one pass of the body
        (AgentConfig.cost_action 'mean' reads both)."""
        return self._act(obs, False)

    def _act(self, obs: torch.Tensor, deterministic: bool) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        h = self.body(obs)
        mean = fp32_head(self.mean, h)
        log_std = fp32_head(self.log_std, h).clamp(LOG_STD_MIN, LOG_STD_MAX)
        u = mean if deterministic else mean + log_std.exp() * torch.randn_like(mean)
        # log N(u; mean, std) minus the tanh Jacobian, log(1 - tanh(u)^2) = 2 (log 2 - u - softplus(-2u))
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        logp = logp - (2 * (math.log(2.0) - u - F.softplus(-2 * u))).sum(-1)
        return torch.tanh(u), logp, torch.tanh(mean)

    def log_prob(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        """log pi(act | obs) (B,) of given actions in [-1, 1] (behaviour cloning by likelihood:
        it fits the spread of the demonstrations as well as their mean)."""
        h = self.body(obs)
        mean, log_std = fp32_head(self.mean, h), fp32_head(self.log_std, h).clamp(LOG_STD_MIN, LOG_STD_MAX)
        a = act.clamp(-1 + 1e-4, 1 - 1e-4)
        u = torch.atanh(a)
        logp = (-0.5 * ((u - mean) / log_std.exp()) ** 2 - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)
        return logp - torch.log1p(-a.pow(2)).sum(-1)
