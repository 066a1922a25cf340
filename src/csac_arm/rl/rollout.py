"""Rollouts: one episode loop for every policy that acts in an env (the learned agent, the
scripted oracle, the noisy oracle that makes demonstrations), and the evaluation of a
policy over many seeded episodes.

A policy here has ``reset(env)`` (after each env reset) and ``act(obs) -> env action``.
"""

from __future__ import annotations

from typing import Callable, Protocol

import numpy as np

from ..common.episodes import EpisodeStats, summarise
from .buffer import ObsAdapter


class Policy(Protocol):
    def reset(self, env) -> None: ...

    def act(self, obs) -> np.ndarray: ...


def to_env_action(a: np.ndarray, low: np.ndarray, high: np.ndarray) -> np.ndarray:
    """[-1, 1] -> the env's action box (identity for the task envs)."""
    return (low + (np.asarray(a) + 1.0) * 0.5 * (high - low)).astype(np.float32)


class AgentPolicy:
    """The agent's actor as a Policy: its mean action (``deterministic``) or a sample, scaled
    to the env's action box."""

    def __init__(self, agent, adapt: ObsAdapter | None = None, deterministic: bool = True):
        self.agent, self.adapt, self.deterministic = agent, adapt, deterministic

    def reset(self, env) -> None:
        self.low, self.high = env.action_space.low, env.action_space.high
        if self.adapt is None:
            self.adapt = ObsAdapter(env.observation_space)

    def act(self, obs) -> np.ndarray:
        vec, pts, mask = self.adapt(obs)
        return to_env_action(self.agent.act(vec, pts, mask, deterministic=self.deterministic), self.low, self.high)


class NoisyPolicy:
    """Another policy's actions plus Gaussian noise, clipped to [-1, 1] (demonstrations)."""

    def __init__(self, policy: Policy, noise: float, rng: np.random.Generator):
        self.policy, self.noise, self.rng = policy, noise, rng

    def reset(self, env) -> None:
        self.policy.reset(env)
        self.shape = env.action_space.shape

    def act(self, obs) -> np.ndarray:
        a = self.policy.act(obs) + self.noise * self.rng.normal(size=self.shape)
        return np.clip(a, -1, 1).astype(np.float32)


StepHook = Callable[[object, np.ndarray, float, object, bool, dict], None]


def run_episode(env, policy: Policy, seed: int | None = None, options: dict | None = None,
                on_step: StepHook | None = None) -> EpisodeStats:
    """One episode of ``policy`` from ``env.reset(seed, options)`` to its end.
    ``on_step(obs, action, reward, next_obs, terminated, info)`` sees every transition."""
    obs, reset_info = env.reset(seed=seed, options=options)
    policy.reset(env)
    ep = EpisodeStats(object=reset_info.get("object"))
    while True:
        a = policy.act(obs)
        nxt, reward, term, trunc, info = env.step(a)
        ep.add(reward, info)
        if on_step is not None:
            on_step(obs, a, reward, nxt, term, info)
        obs = nxt
        if term or trunc:
            return ep


def env_horizon(env) -> int | None:
    """The env's episode length limit: a task env's ``max_steps``, else its Gymnasium spec's
    ``max_episode_steps`` (None if it has none)."""
    steps = getattr(getattr(env.unwrapped, "cfg", None), "max_steps", None)
    spec = getattr(env, "spec", None)
    return steps if steps is not None else getattr(spec, "max_episode_steps", None)


def evaluate(policy: Policy, env, episodes: int, seed: int = 0, per_episode: bool = False,
             on_step: Callable[[int, object], None] | None = None, progress=None) -> dict:
    """Metrics (``common.episodes.summarise``) of ``policy`` over ``episodes`` episodes with
    seeds seed, seed + 1, ...; ``per_episode`` adds their rows under 'episodes';
    ``on_step(episode, obs)`` is called after every step (videos); ``progress`` wraps the
    episode range (e.g. a tqdm factory)."""
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    eps = []
    for k in (progress or (lambda r: r))(range(episodes)):
        hook = None if on_step is None else (lambda o, a, r, nxt, term, info, k=k: on_step(k, nxt))
        eps.append(run_episode(env, policy, seed=seed + k, on_step=hook))
    out = summarise(eps, horizon=env_horizon(env))
    if per_episode:
        out["episodes"] = [e.as_dict() for e in eps]
    return out


def evaluate_policy(agent, env, adapt: ObsAdapter | None, episodes: int, seed: int = 0, per_episode: bool = False,
                    deterministic: bool = True, on_step=None) -> dict:
    """The agent's metrics over ``episodes`` held-out episodes: its mean action by default,
    sampled actions with ``deterministic=False``."""
    return evaluate(AgentPolicy(agent, adapt, deterministic), env, episodes, seed=seed, per_episode=per_episode,
                    on_step=on_step)
