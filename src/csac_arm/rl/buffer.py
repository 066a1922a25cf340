"""Replay buffer with a cost channel beside the reward, for dict observations.

Observations are split by ``ObsAdapter`` into a flat vector (every key but the points)
and, for point-cloud observations, the points and their mask. Storage is preallocated
NumPy (float32), so memory is bounded: ``bytes_per_transition`` says how much, e.g.
state observations (31 numbers) with 8 actions: 2 x 31 x 4 + 8 x 4 + 3 x 4 = 292 B,
i.e. 29 MB for 100,000 transitions; points (160 x 9) add 2 x (5760 + 160) B.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch
from gymnasium import spaces


class Batch(NamedTuple):
    """A minibatch; B transitions."""

    obs: torch.Tensor  # (B, D) flat observation
    act: torch.Tensor  # (B, A)
    reward: torch.Tensor  # (B,)
    cost: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, D)
    done: torch.Tensor  # (B,) 1 where the episode terminated (not truncated)
    points: torch.Tensor | None = None  # (B, N, F)
    mask: torch.Tensor | None = None  # (B, N) bool
    next_points: torch.Tensor | None = None
    next_mask: torch.Tensor | None = None
    feat: torch.Tensor | None = None  # (B, F) stored PointNet features (ReplayBuffer.cache_features), not points
    next_feat: torch.Tensor | None = None


class ObsAdapter:
    """Dict (or Box) observation -> (vector (D,), points (N, F) | None, mask (N,) | None)."""

    def __init__(self, space: spaces.Space):
        if isinstance(space, spaces.Box):
            self.keys, self.dim, self.points_shape = None, int(np.prod(space.shape)), None
            return
        if not isinstance(space, spaces.Dict):
            raise ValueError(f"unsupported observation space {space}")
        self.keys = sorted(k for k in space.spaces if k != "points")
        self.dim = int(sum(np.prod(space[k].shape) for k in self.keys))
        self.points_shape = tuple(space["points"].shape) if "points" in space.spaces else None
        if self.points_shape and "part_present" not in space.spaces:
            raise ValueError("point observations need the 'part_present' flags beside them")
        self.per_part = self.points_shape[0] // space["part_present"].shape[0] if self.points_shape else 0

    def __call__(self, obs) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
        if self.keys is None:
            return np.asarray(obs, dtype=np.float32).reshape(-1), None, None
        vec = np.concatenate([np.asarray(obs[k], dtype=np.float32).reshape(-1) for k in self.keys])
        if self.points_shape is None:
            return vec, None, None
        return vec, np.asarray(obs["points"], dtype=np.float32), np.repeat(obs["part_present"] > 0.5, self.per_part)


FEATURE_KEYS = ("feat", "next_feat", "feat_ok")
"""A caching buffer's (``cache_features``) arrays of stored features."""


class ReplayBuffer:
    def __init__(self, capacity: int, obs_dim: int, act_dim: int, points_shape: tuple[int, int] | None = None):
        if capacity <= 0:
            raise ValueError(f"replay capacity must be positive, got {capacity}")
        self.capacity, self.size, self.pos = capacity, 0, 0
        f = np.float32
        self.obs, self.next_obs = np.zeros((capacity, obs_dim), f), np.zeros((capacity, obs_dim), f)
        self.act = np.zeros((capacity, act_dim), f)
        self.reward, self.cost, self.done = np.zeros(capacity, f), np.zeros(capacity, f), np.zeros(capacity, f)
        self.points_shape = points_shape
        if points_shape is not None:
            self.points, self.next_points = np.zeros((capacity, *points_shape), f), np.zeros((capacity, *points_shape), f)
            self.mask, self.next_mask = np.zeros((capacity, points_shape[0]), bool), np.zeros((capacity, points_shape[0]), bool)
        self.encode = None  # cache_features' encoder; None: batches carry the clouds

    def cache_features(self, encode, dim: int) -> None:
        """From now on batches carry each cloud's feature ``encode(points, mask) -> (n, dim)``
        instead of the cloud (SEER's stored embeddings: the encoder must no longer change).
        A row is encoded the first time it is sampled after it was stored (the rows stored before
        this call included), in one call for all of a batch's new rows."""
        if self.points_shape is None:
            raise ValueError("cache_features needs a buffer of point clouds")
        f = np.float32
        self.encode, self.feat_dim = encode, dim
        self.feat, self.next_feat = np.zeros((self.capacity, dim), f), np.zeros((self.capacity, dim), f)
        self.feat_ok = np.zeros(self.capacity, bool)  # which rows' features are those of their clouds

    def _fill_features(self, idx: np.ndarray, chunk: int = 1024) -> None:
        missing = np.unique(idx[~self.feat_ok[idx]])
        for s in range(0, len(missing), chunk):
            rows = missing[s: s + chunk]
            self.feat[rows] = self.encode(self.points[rows], self.mask[rows])
            self.next_feat[rows] = self.encode(self.next_points[rows], self.next_mask[rows])
            self.feat_ok[rows] = True

    @property
    def bytes_per_transition(self) -> int:
        arrays = [self.obs, self.next_obs, self.act, self.reward, self.cost, self.done]
        if self.points_shape is not None:
            arrays += [self.points, self.next_points, self.mask, self.next_mask]
        return int(sum(a.itemsize * int(np.prod(a.shape[1:])) for a in arrays))

    def add(self, obs, act, reward: float, cost: float, next_obs, done: bool) -> None:
        """obs, next_obs: (vector, points, mask) triples from ObsAdapter."""
        i = self.pos
        self.obs[i], self.next_obs[i], self.act[i] = obs[0], next_obs[0], act
        self.reward[i], self.cost[i], self.done[i] = reward, cost, float(done)
        if self.points_shape is not None:
            self.points[i], self.mask[i] = obs[1], obs[2]
            self.next_points[i], self.next_mask[i] = next_obs[1], next_obs[2]
            if self.encode is not None:
                self.feat_ok[i] = False
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)

    def sample_indices(self, n: int, rng: np.random.Generator) -> np.ndarray:
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return rng.integers(0, self.size, size=n)

    def batch(self, idx: np.ndarray, device: str | torch.device = "cpu") -> Batch:
        t = lambda a: torch.as_tensor(a[idx], device=device)  # noqa: E731
        extra = {}
        if self.encode is not None:
            self._fill_features(idx)
            extra = dict(feat=t(self.feat), next_feat=t(self.next_feat))
        elif self.points_shape is not None:
            extra = dict(points=t(self.points), mask=t(self.mask), next_points=t(self.next_points),
                         next_mask=t(self.next_mask))
        return Batch(obs=t(self.obs), act=t(self.act), reward=t(self.reward), cost=t(self.cost),
                     next_obs=t(self.next_obs), done=t(self.done), **extra)

    def sample(self, n: int, rng: np.random.Generator, device="cpu") -> Batch:
        return self.batch(self.sample_indices(n, rng), device)

    def state_dict(self) -> dict:
        keys = ["obs", "next_obs", "act", "reward", "cost", "done"]
        if self.points_shape is not None:
            keys += ["points", "next_points", "mask", "next_mask"]
        if self.encode is not None:  # a resumed run reads the features the uninterrupted one would
            keys += list(FEATURE_KEYS)
        return dict(size=self.size, pos=self.pos, capacity=self.capacity,
                    **{k: getattr(self, k)[: self.size].copy() for k in keys})

    def load_state_dict(self, state: dict) -> None:
        if state["capacity"] != self.capacity:
            raise ValueError(f"buffer checkpoint has capacity {state['capacity']}, this buffer {self.capacity}")
        self.size, self.pos = state["size"], state["pos"]
        for k, v in state.items():
            if k in FEATURE_KEYS and self.encode is None:
                continue  # stored features of a frozen encoder this buffer does not cache
            if isinstance(v, np.ndarray):
                if v.shape[1:] != getattr(self, k).shape[1:]:
                    raise ValueError(f"buffer checkpoint field {k} has shape {v.shape[1:]}, expected "
                                     f"{getattr(self, k).shape[1:]}")
                getattr(self, k)[: len(v)] = v
        if self.encode is not None and "feat_ok" not in state:
            self.feat_ok[:] = False
