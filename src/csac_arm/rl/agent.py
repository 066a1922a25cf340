"""SAC, SAC with an energy penalty in the reward, and energy-constrained SAC (the paper's
method, Algorithm 1), one class with a ``method`` switch so that the three share every
line they have in common.

An update reads top to bottom: critics (reward twins, Eq. 21, 23), cost critics (Eq.
22, 24), actor (Eq. 25), temperature, multiplier (Eq. 26), target networks (Eq. 27).
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict

import numpy as np
import torch

from ..perception.pointnet import PointNet
from . import losses
from .buffer import Batch
from .config import METHODS, SAVED_AGENT_DEFAULTS, AgentConfig
from .lagrange import Lagrange, PIDLagrange
from .networks import Actor, EnsembleCritic
from .schedule import BudgetSchedule


class DivergenceError(FloatingPointError):
    """A loss became non-finite; the update was not applied."""


class Agent:
    """Actor, critic ensemble (2 reward members, + 2 cost members for 'csac'), temperature,
    multiplier. obs_dim is the flat observation size; point clouds add (N, F)."""

    def __init__(self, obs_dim: int, act_dim: int, cfg: AgentConfig = AgentConfig(),
                 points_shape: tuple[int, int] | None = None, total_steps: int | None = None):
        if cfg.device.startswith("cuda") and not torch.cuda.is_available():
            raise ValueError("device 'cuda' was asked for but CUDA is not available")
        cfg = cfg.for_points(points_shape is not None)  # resolves encoder 'auto'
        self.cfg, self.act_dim, self.device = cfg, act_dim, torch.device(cfg.device)
        self.obs_dim, self.points_shape = obs_dim, points_shape
        self.encoder = (PointNet(points_shape[1], centroids=cfg.point_centroids).to(self.device)
                        if cfg.encoder == "shared" else None)
        feat = obs_dim + (self.encoder.feature_dim if self.encoder is not None else 0)
        self.n_reward = 2
        members = 4 if cfg.method == "csac" else 2
        self.actor = Actor(feat, act_dim, cfg.hidden, cfg.layer_norm).to(self.device)
        self.critic = EnsembleCritic(feat, act_dim, members, cfg.hidden, cfg.layer_norm).to(self.device)
        self.critic_target = copy.deepcopy(self.critic).requires_grad_(False)
        self.encoder_target = (copy.deepcopy(self.encoder).requires_grad_(False)
                               if self.encoder is not None and cfg.target_encoder else None)
        critic_params = list(self.critic.parameters()) + (list(self.encoder.parameters()) if self.encoder else [])
        # one fused kernel per step (2.4x faster than foreach's multi-tensor ops on the
        # critic ensemble here, the same Adam); foreach where fused is not built
        adam = dict(fused=True) if self.device.type in ("cpu", "cuda") else dict(foreach=True)
        self.critic_opt = torch.optim.Adam(critic_params, lr=cfg.critic_lr, **adam)
        self.actor_opt = torch.optim.Adam(self.actor.parameters(), lr=cfg.actor_lr, **adam)
        self.log_alpha = torch.tensor(np.log(cfg.init_alpha), dtype=torch.float32, device=self.device,
                                      requires_grad=True)
        self.alpha_opt = torch.optim.Adam([self.log_alpha], lr=cfg.alpha_lr, **adam)
        self.target_entropy = -float(act_dim) if cfg.target_entropy is None else cfg.target_entropy
        cap = math.inf if cfg.lambda_max is None else cfg.lambda_max
        self.multiplier = (PIDLagrange(*cfg.pid_gains, init=cfg.lambda_init, max_value=cap)
                           if cfg.multiplier == "pid" else Lagrange(cfg.lambda_init, cfg.lambda_lr, cap))
        self.budget = BudgetSchedule(cfg.budget, fractions=cfg.budget_in_fractions, total_steps=total_steps)
        self.episode_cost = float("nan")  # set by the trainer for cost_estimate='episodes'
        self.deterministic_cost = float("nan")  # ... and for 'deterministic'
        # The update's forward passes, compiled when asked (acting keeps the eager modules: its
        # batch sizes vary, and each new shape would be compiled anew).
        fwd = torch.compile if cfg.compile else (lambda f: f)
        self._critic_fwd, self._target_fwd = fwd(self.critic.forward), fwd(self.critic_target.forward)
        self._actor_fwd = fwd(self.actor.forward)
        self._actor_mean_fwd = fwd(self.actor.sample_with_mean)
        self._encoder_fwd = fwd(self.encoder.forward) if self.encoder else None
        # without a target encoder the online one reads s' for the critic target too (DrQ-v2)
        self._encoder_target_fwd = (fwd(self.encoder_target.forward) if self.encoder_target is not None
                                    else self._encoder_fwd)
        self.encoder_frozen = False  # encoder_freeze_step passed: the PointNet no longer trains
        self._polyak_lists()

    def _polyak_lists(self) -> None:
        """The online parameters and their Polyak targets (the target PointNet's while it trains)."""
        enc = self.encoder_target is not None and not self.encoder_frozen
        self._online = list(self.critic.parameters()) + (list(self.encoder.parameters()) if enc else [])
        self._target = list(self.critic_target.parameters()) + (list(self.encoder_target.parameters()) if enc else [])

    def freeze_encoder(self) -> None:
        """SEER (AgentConfig.encoder_freeze_step): the PointNet stops training, and the target
        PointNet takes its weights, so that one stored feature per cloud serves s and s' alike."""
        self.encoder.requires_grad_(False)  # no gradient, so Adam skips it from here on
        if self.encoder_target is not None:
            self.encoder_target.load_state_dict(self.encoder.state_dict())
        self.encoder_frozen = True
        self._polyak_lists()

    @torch.no_grad()
    def encode(self, points: np.ndarray, mask: np.ndarray | None) -> np.ndarray:
        """(n, N, F) clouds -> (n, feature_dim) float32 PointNet features, as the update computes
        them (AgentConfig.encoder_precision): what a frozen encoder's replay buffer stores."""
        t = lambda a: None if a is None else torch.as_tensor(a, device=self.device)  # noqa: E731
        with self._encoder_autocast():
            return self.encoder(t(points), t(mask)).float().cpu().numpy()

    def _encoder_autocast(self):
        """The PointNet's number format in the update and in ``encode``: bfloat16 under
        encoder_precision 'bf16' or under the update's own precision 'bf16' (for_points allows
        no other pairing), float32 otherwise."""
        bf16 = "bf16" in (self.cfg.encoder_precision, self.cfg.precision)
        return torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=bf16)

    # ------------------------------------------------------------------ features
    def _features(self, obs, points, mask, enc) -> torch.Tensor:
        """The encoder ``enc``'s point feature (eager for acting, the compiled online or target
        one in the update) beside the flat observation; obs alone without an encoder."""
        if self.encoder is None:
            return obs
        return torch.cat([enc(points, mask), obs], dim=-1)

    def _update_features(self, obs, points, mask, enc, grad_rows: int | None = None,
                         stored: torch.Tensor | None = None) -> torch.Tensor:
        """``_features`` inside the update: the encoder under AgentConfig.encoder_precision, and
        with ``grad_rows`` its graph kept for that many random rows only (the rest computed
        without one; every value as the full pass's, the encoder's gradient scaled by B / rows).
        ``stored``: the frozen encoder's features from the replay buffer, used as they are."""
        if self.encoder is None:
            return obs
        if stored is not None:
            if not self.encoder_frozen:
                raise ValueError("a batch of stored PointNet features needs a frozen encoder (encoder_freeze_step)")
            return torch.cat([stored, obs], dim=-1)
        with self._encoder_autocast():
            n = points.shape[0]
            if grad_rows is None or grad_rows >= n or not torch.is_grad_enabled():
                f = enc(points, mask).float()
            else:
                # a random subset: a batch's first rows may be all demonstrations (symmetric sampling)
                order = torch.randperm(n, device=points.device)
                keep, rest = order[:grad_rows], order[grad_rows:]
                rows = lambda i: (points[i], None if mask is None else mask[i])  # noqa: E731
                with torch.no_grad():
                    f_rest = enc(*rows(rest)).float()
                f_keep, k = enc(*rows(keep)).float(), n / grad_rows
                f_keep = f_keep * k - (f_keep * (k - 1)).detach()  # the same value, k times the gradient
                f = torch.cat([f_keep, f_rest])[torch.argsort(order)]
        return torch.cat([f, obs], dim=-1)

    @torch.no_grad()
    def act(self, obs: np.ndarray, points: np.ndarray | None = None, mask: np.ndarray | None = None,
            deterministic: bool = False) -> np.ndarray:
        """One action (A,) for one flat observation (D,) [+ points (N, F), mask (N,)]."""
        t = lambda a: None if a is None else torch.as_tensor(a, device=self.device).unsqueeze(0)  # noqa: E731
        a, _ = self.actor(self._features(t(obs), t(points), t(mask), self.encoder), deterministic=deterministic)
        return a[0].cpu().numpy()

    @torch.no_grad()
    def act_batch(self, obs: np.ndarray, points: np.ndarray | None = None, mask: np.ndarray | None = None,
                  deterministic: bool = False) -> np.ndarray:
        """Actions (N, A) for N observations (N, D) [+ points (N, P, F), mask (N, P)]: one
        forward pass for several environments."""
        t = lambda a: None if a is None else torch.as_tensor(a, device=self.device)  # noqa: E731
        a, _ = self.actor(self._features(t(obs), t(points), t(mask), self.encoder), deterministic=deterministic)
        return a.cpu().numpy()

    @property
    def alpha(self) -> float:
        return float(self.log_alpha.detach().exp())

    @property
    def lam(self) -> float:
        return self.multiplier.value if self.cfg.method == "csac" else 0.0

    # ------------------------------------------------------------------ update
    def update(self, b: Batch, step: int, actor: bool = True, n_demo: int = 0) -> dict[str, float]:
        """One gradient step of every part on batch ``b``; ``actor=False`` updates the critics
        (and their targets) only. The first ``n_demo`` rows are demonstrations (for bc_weight).
        With precision 'bf16' the forward passes run under bfloat16 autocast (see AgentConfig)."""
        freeze = self.cfg.encoder_freeze_step
        if freeze is not None and step >= freeze and not self.encoder_frozen:
            self.freeze_encoder()
        with torch.autocast(self.device.type, dtype=torch.bfloat16, enabled=self.cfg.precision == "bf16"):
            return self._update(b, step, actor, n_demo)

    def _update(self, b: Batch, step: int, actor: bool, n_demo: int) -> dict[str, float]:
        cfg, alpha = self.cfg, self.log_alpha.exp().detach()
        reward = b.reward - cfg.penalty_weight * b.cost if cfg.method == "sac-penalty" else b.reward
        feat = self._update_features(b.obs, b.points, b.mask, self._encoder_fwd, cfg.encoder_grad_rows, b.feat)

        # --- critics (reward twins, Eq. 21/23) and cost critics (Eq. 22/24), one ensemble
        mean_cost = cfg.method == "csac" and cfg.cost_action == "mean"
        with torch.no_grad():
            next_feat_pi = self._update_features(b.next_obs, b.next_points, b.next_mask, self._encoder_fwd,
                                                 stored=b.next_feat)
            # a frozen target PointNet has the online one's weights (freeze_encoder)
            next_feat = (self._update_features(b.next_obs, b.next_points, b.next_mask, self._encoder_target_fwd)
                         if self.encoder_target is not None and not self.encoder_frozen else next_feat_pi)
            if mean_cost:
                next_act, next_logp, next_mean = self._actor_mean_fwd(next_feat_pi)
            else:
                next_act, next_logp = self._actor_fwd(next_feat_pi)
            # cost_action 'mean': Q_c follows the deterministic policy mu, Q_r the sampled a'
            next_q = self._target_fwd(next_feat, self._per_member(next_act, self._smoothed(next_mean))
                                      if mean_cost else next_act)
            y_r = losses.reward_target(reward, b.done, next_q[: self.n_reward], next_logp, alpha, cfg.gamma)
            y_c = (losses.cost_target(b.cost, b.done, next_q[self.n_reward:], cfg.gamma)
                   if cfg.method == "csac" else None)
        q = self._critic_fwd(feat, b.act)
        loss_q = losses.critic_loss(q[: self.n_reward], y_r)
        loss_qc = losses.critic_loss(q[self.n_reward:], y_c) if y_c is not None else torch.zeros((), device=q.device)
        self._step(self.critic_opt, loss_q + loss_qc, "critic", dict(reward_critic=loss_q, cost_critic=loss_qc))
        if not actor:
            with torch.no_grad():
                torch._foreach_lerp_(self._target, self._online, cfg.tau)
            return dict(loss_reward_critic=loss_q.item(), loss_cost_critic=loss_qc.item())

        # --- actor (Eq. 25): alpha log pi - Q_r + lambda Q_c; features detached from the encoder
        feat_d = feat.detach()
        act, logp, mean_act = self._actor_mean_fwd(feat_d) if mean_cost else (*self._actor_fwd(feat_d), None)
        self.critic.requires_grad_(False)  # the actor's backward needs dQ/da, not the critics' weight grads
        q_pi = self._critic_fwd(feat_d, self._per_member(act, self._smoothed(mean_act)) if mean_cost else act)
        qc_pi = q_pi[self.n_reward:]
        self.critic.requires_grad_(True)
        lam = self.lam
        loss_pi = losses.actor_loss(logp, q_pi[: self.n_reward], alpha,
                                    qc_pi if cfg.method == "csac" else None, lam)
        if cfg.bc_weight > 0 and n_demo > 0:
            demo_act, _ = self.actor(feat_d[:n_demo], deterministic=True)
            q_scale = q_pi[: self.n_reward].min(dim=0).values.abs().mean().detach().clamp_min(1e-6)
            loss_pi = loss_pi / q_scale + cfg.bc_weight * losses.bc_loss(demo_act, b.act[:n_demo])
        self._step(self.actor_opt, loss_pi, "actor", dict(actor=loss_pi))

        # --- temperature
        loss_alpha = losses.alpha_loss(self.log_alpha, logp, self.target_entropy)
        self._step(self.alpha_opt, loss_alpha, "alpha", dict(alpha=loss_alpha))

        # --- multiplier (Eq. 26) against the scheduled budget theta
        theta = self.budget(step)
        jc = float("nan")
        if cfg.method == "csac":
            jc = self._cost_estimate(b, qc_pi)
            if np.isfinite(jc):
                self.multiplier.update(jc, theta)

        # --- target networks (Eq. 27)
        with torch.no_grad():
            torch._foreach_lerp_(self._target, self._online, cfg.tau)
        return dict(loss_reward_critic=loss_q.item(), loss_cost_critic=loss_qc.item(), loss_actor=loss_pi.item(),
                    loss_alpha=loss_alpha.item(), alpha=self.alpha, lam=self.lam, theta=theta, cost_estimate=jc,
                    q_reward=q[: self.n_reward].mean().item(), entropy=-logp.mean().item())

    def _per_member(self, reward_act: torch.Tensor, cost_act: torch.Tensor) -> torch.Tensor:
        """(E, B, A): the reward members' action and the cost members' (one critic pass for both)."""
        n_cost = self.critic.members - self.n_reward
        return torch.cat([reward_act.expand(self.n_reward, *reward_act.shape),
                          cost_act.expand(n_cost, *cost_act.shape)])

    def _smoothed(self, mean_act: torch.Tensor) -> torch.Tensor:
        """mu(s) with AgentConfig.cost_smoothing's clipped noise, inside the action box."""
        sigma = self.cfg.cost_smoothing
        if sigma <= 0:
            return mean_act
        noise = (torch.randn_like(mean_act) * sigma).clamp(-2.5 * sigma, 2.5 * sigma)
        return (mean_act + noise).clamp(-1.0, 1.0)

    def _cost_estimate(self, b: Batch, qc_pi: torch.Tensor) -> float:
        how = self.cfg.cost_estimate
        if how == "batch":
            return b.cost.mean().item()
        if how == "episodes":
            return self.episode_cost
        if how == "deterministic":
            return self.deterministic_cost
        return (1.0 - self.cfg.gamma) * qc_pi.max(dim=0).values.mean().item()

    def _step(self, opt: torch.optim.Optimizer, loss: torch.Tensor, what: str, parts: dict) -> None:
        if not torch.isfinite(loss):
            bad = [k for k, v in parts.items() if not torch.isfinite(v)]
            raise DivergenceError(f"non-finite {what} loss ({', '.join(bad) or what}); update not applied")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    # ------------------------------------------------------------------ state
    def state_dict(self) -> dict:
        return dict(config=asdict(self.cfg), actor=self.actor.state_dict(), critic=self.critic.state_dict(),
                    critic_target=self.critic_target.state_dict(),
                    encoder=self.encoder.state_dict() if self.encoder else None,
                    encoder_target=self.encoder_target.state_dict() if self.encoder_target is not None else None,
                    actor_opt=self.actor_opt.state_dict(), critic_opt=self.critic_opt.state_dict(),
                    alpha_opt=self.alpha_opt.state_dict(), log_alpha=self.log_alpha.detach().cpu(),
                    multiplier=self.multiplier.state_dict(), episode_cost=self.episode_cost,
                    deterministic_cost=self.deterministic_cost, encoder_frozen=self.encoder_frozen)

    def load_values(self, state: dict) -> None:
        """The critics (and targets), temperature and multiplier value of another run's agent
        ``state``, its optimisers and config left out (fine-tuning under this run's budget)."""
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        value = float(state["multiplier"]["value"])
        if isinstance(self.multiplier, PIDLagrange) and self.multiplier.ki > 0:
            self.multiplier.integral = value / self.multiplier.ki  # its output is the integral's, at zero error
        self.multiplier.value = value

    def load_state_dict(self, state: dict) -> None:
        # Fields a file predates take the value its run had; compiling changes speed, not weights.
        saved = {**SAVED_AGENT_DEFAULTS, **state["config"], "compile": self.cfg.compile}
        if "budget" in saved and saved["budget"] is not None:
            saved["budget"] = tuple(tuple(p) for p in saved["budget"])
        mine = asdict(self.cfg)
        diff = {k: (saved.get(k), mine.get(k)) for k in set(saved) | set(mine) if saved.get(k) != mine.get(k)}
        if diff:
            raise ValueError(f"checkpoint was made with another agent config (saved, this run): {diff}")
        self.actor.load_state_dict(state["actor"])
        self.critic.load_state_dict(state["critic"])
        self.critic_target.load_state_dict(state["critic_target"])
        if self.encoder is not None:
            self.encoder.load_state_dict(state["encoder"])
            if self.encoder_target is not None:
                self.encoder_target.load_state_dict(state["encoder_target"])
        self.actor_opt.load_state_dict(state["actor_opt"])
        self.critic_opt.load_state_dict(state["critic_opt"])
        self.alpha_opt.load_state_dict(state["alpha_opt"])
        with torch.no_grad():
            self.log_alpha.copy_(state["log_alpha"])
        self.multiplier.load_state_dict(state["multiplier"])
        self.episode_cost = state["episode_cost"]
        self.deterministic_cost = state.get("deterministic_cost", float("nan"))
        if state.get("encoder_frozen"):
            self.freeze_encoder()


__all__ = ["Agent", "AgentConfig", "DivergenceError", "METHODS"]
