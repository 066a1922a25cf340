"""Per-part point sampling (paper Eqs. 10-14) and the ablation baselines.

Frame-consistent uncertainty-aware sampling ('fcua'): for each part l with pixels,
  w_ua = softmax(U_l)                    (Eq. 10), U_l the part's normalised entropies
  d    = min over the queue Q_l of ||p - q||   (Eq. 11), Q_l the previous frame's N_s points
  w_fc = 2 ** (-k_fc * d)                (Eq. 12), 1 when the queue is empty
  w    = w_ua * w_fc                     (Eq. 13), N_s points drawn by w (Eq. 14)
Baselines: 'random' (i.i.d. uniform over the part's pixels), 'fps' (farthest-point
sampling from a random start), 'uniform' (evenly spaced over the part's pixels in
raster order). Every point carries xyz and the one-hot of its part class; a part
with no pixels yields zeros and a presence flag of 0 (never NaN). Deterministic under
the seed given at construction or to ``reset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..envs.objects import PART_CLASSES, PART_ID

SAMPLERS = ("fcua", "random", "fps", "uniform")
OBJECT_PARTS = tuple(PART_ID[c] for c in PART_CLASSES if c != "other")


@dataclass(frozen=True)
class SamplerConfig:
    """Point sampling settings."""

    n_points: int = 32
    """N_s: points per part."""
    k_fc: float = 40.0
    """Decay of the frame-consistency weight, per metre (Eq. 12)."""
    method: str = "fcua"
    """'fcua' (the paper's), or the baselines 'random', 'fps', 'uniform'."""
    parts: tuple[int, ...] = OBJECT_PARTS
    """Part class ids sampled, in output order (default: all but 'other')."""
    uncertainty_weights: bool = True
    """'fcua': weigh points by softmax(U) (Eq. 10); False: w_ua = 1 (the ablation)."""
    frame_consistency: bool = True
    """'fcua': weigh points by their distance to the previous frame's sample (Eqs. 11-12);
    False: w_fc = 1 (the ablation)."""

    def __post_init__(self):
        if self.method not in SAMPLERS:
            raise ValueError(f"unknown sampler {self.method!r}; known: {SAMPLERS}")
        if self.n_points < 1 or self.k_fc <= 0:
            raise ValueError(f"SamplerConfig needs n_points >= 1 and k_fc > 0, got {self}")
        bad = [p for p in self.parts if not 0 <= p < len(PART_CLASSES)]
        if bad:
            raise ValueError(f"SamplerConfig.parts has unknown class ids {bad}")


class PartPointSampler:
    """``sample(points, labels, uncertainty)`` -> (features (P*N_s, 3 + C), presence (P,)).

    points: (H, W, 3) or (M, 3) lifted points; labels: (H, W) or (M,) part ids;
    uncertainty: same shape as labels, in [0, 1] (only 'fcua' uses it).
    ``consistency_points`` (same shape as points; e.g. world frame) are what the
    queue distance is measured in, when the output frame moves between frames.
    """

    def __init__(self, cfg: SamplerConfig = SamplerConfig(), seed: int = 0):
        self.cfg = cfg
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """New episode: empty the queues (and reseed if a seed is given)."""
        if seed is not None:
            self.rng = np.random.default_rng(seed)
        self.queue: dict[int, np.ndarray] = {}

    @property
    def out_shape(self) -> tuple[int, int]:
        return len(self.cfg.parts) * self.cfg.n_points, 3 + len(PART_CLASSES)

    def sample(self, points: np.ndarray, labels: np.ndarray, uncertainty: np.ndarray | None = None,
               consistency_points: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        lab = np.asarray(labels).reshape(-1)
        if lab.shape[0] != pts.shape[0]:
            raise ValueError(f"labels ({lab.shape[0]} values) do not match points ({pts.shape[0]})")
        if lab.size and (lab.min() < 0 or lab.max() >= len(PART_CLASSES)):
            bad = sorted(set(lab[(lab < 0) | (lab >= len(PART_CLASSES))].tolist()))
            raise ValueError(f"label map holds unknown part classes {bad}")
        unc = None if uncertainty is None else np.asarray(uncertainty, dtype=np.float64).reshape(-1)
        if self.cfg.method == "fcua" and (unc is None or unc.shape != lab.shape):
            raise ValueError("the 'fcua' sampler needs an uncertainty map of the labels' shape")
        ref = pts if consistency_points is None else np.asarray(consistency_points, dtype=np.float64).reshape(-1, 3)
        n, c = self.cfg.n_points, len(PART_CLASSES)
        feats = np.zeros((len(self.cfg.parts), n, 3 + c), dtype=np.float32)
        present = np.zeros(len(self.cfg.parts), dtype=np.float32)
        valid = np.isfinite(pts @ np.ones(3))  # a NaN or inf coordinate makes the sum non-finite; 10x all(axis=1)
        for i, part in enumerate(self.cfg.parts):
            idx = np.flatnonzero((lab == part) & valid)
            feats[i, :, 3 + part] = 1.0
            if idx.size == 0:
                self.queue.pop(part, None)
                continue
            chosen = idx[self._choose(part, idx, pts, ref, unc)]
            feats[i, :, :3] = pts[chosen]
            present[i] = 1.0
            self.queue[part] = ref[chosen]
        return feats.reshape(-1, 3 + c), present

    def _choose(self, part: int, idx: np.ndarray, pts, ref, unc) -> np.ndarray:
        n, m, method = self.cfg.n_points, idx.size, self.cfg.method
        if method == "random":
            return self.rng.choice(m, size=n, replace=m < n)
        if method == "uniform":
            return np.linspace(0, m - 1, n).round().astype(int)
        if method == "fps":
            return farthest_point_indices(pts[idx], n, self.rng)
        log_w = unc[idx] - unc[idx].max() if self.cfg.uncertainty_weights else np.zeros(m)  # log softmax(U) (Eq. 10)
        if part in self.queue and self.cfg.frame_consistency:  # log2 w_fc = -k_fc d (Eqs. 11-13), natural log
            log_w = log_w - self.cfg.k_fc * np.log(2.0) * queue_distances(ref[idx], self.queue[part])
        if m < n:
            p = np.exp(log_w - log_w.max())
            return self.rng.choice(m, size=n, replace=True, p=p / p.sum())
        # n draws without replacement, each proportional to w: the n largest log w + Gumbel
        # noise (Efraimidis-Spirakis); O(M), where Generator.choice(p=..., replace=False) is not
        keys = log_w + self.rng.gumbel(size=m)
        return np.argpartition(-keys, n - 1)[:n]


def queue_distances(points: np.ndarray, queue: np.ndarray) -> np.ndarray:
    """d (M,) of Eq. 11: distance of each point (M, 3) to its nearest queue point (Q, 3)."""
    # ||p - q||^2 = ||p||^2 + (||q||^2 - 2 p.q): one matrix product and no (M, Q, 3)
    # temporary; laid out (Q, M) so that the min runs over rows, several times faster
    # than a min over the short last axis of (M, Q)
    g = queue @ points.T
    g *= -2.0
    g += (queue**2).sum(1)[:, None]
    return np.sqrt(np.maximum(g.min(axis=0) + (points**2).sum(1), 0.0))


def frame_consistency_weights(points: np.ndarray, queue: np.ndarray, k_fc: float) -> np.ndarray:
    """w_fc = 2 ** (-k_fc * d) (Eq. 12)."""
    return np.exp2(-k_fc * queue_distances(points, queue))


def farthest_point_indices(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """n indices of farthest-point sampling over points (M, 3); repeats when M < n."""
    m = points.shape[0]
    if m <= n:
        return np.concatenate([np.arange(m), rng.choice(m, size=n - m)]) if m < n else np.arange(m)
    chosen = np.empty(n, dtype=int)
    chosen[0] = rng.integers(m)
    dist = ((points - points[chosen[0]]) ** 2).sum(1)
    for k in range(1, n):
        chosen[k] = int(dist.argmax())
        dist = np.minimum(dist, ((points - points[chosen[k]]) ** 2).sum(1))
    return chosen


SAMPLER_VARIANTS = {
    "fcua": SamplerConfig(),
    "fcua-no-uncertainty": SamplerConfig(uncertainty_weights=False),
    "fcua-no-consistency": SamplerConfig(frame_consistency=False),
    "random": SamplerConfig(method="random"),
    "fps": SamplerConfig(method="fps"),
    "uniform": SamplerConfig(method="uniform"),
}
"""The one registry of the sampler rows of the paper's ablation, by name (a run's
``sampler`` field, the CLI's choices, the tables)."""
