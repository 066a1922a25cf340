"""PointNet encoder (paper Table 2): shared MLP (64, 128, 256) -> max pool -> FC 256 -> 128."""

from __future__ import annotations

import torch
from torch import nn


class PointNet(nn.Module):
    """points: (B, N, D) with D = 3 + C, mask: (B, N) bool/float (1 = real point) -> (B, 128).

    The shared MLP acts on every point alike and max pooling is symmetric, so the
    feature does not depend on the points' order. Masked points are left out of the
    pool; a cloud with no real point gives the feature of an all-zero pool.

    ``centroids``: the feature also carries each part class's centroid (the mean xyz of its
    real points, by the one-hot columns; zero for a class with none), 3 * C more numbers.
    Max pooling keeps which features occur, not precisely where: a grasp needs the handle's
    offset from the tool to about a centimetre, which the mean gives directly.
    """

    def __init__(self, in_dim: int, feature_dim: int = 128, widths=(64, 128, 256), fc: int = 256,
                 centroids: bool = False):
        super().__init__()
        layers, d = [], in_dim
        for w in widths:
            layers += [nn.Linear(d, w), nn.LayerNorm(w), nn.ReLU()]
            d = w
        self.shared = nn.Sequential(*layers)
        self.head = nn.Sequential(nn.Linear(d, fc), nn.ReLU(), nn.Linear(fc, feature_dim))
        self.centroids = centroids
        self.in_dim, self.feature_dim = in_dim, feature_dim + (3 * (in_dim - 3) if centroids else 0)
        self.point_dim = d
        """Width of the shared MLP's per-point features (``point_features``)."""

    def forward(self, points: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        return self.pool(self.point_features(points), points, mask)

    def point_features(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, D) points -> the shared MLP's per-point features (B, N, point_dim)."""
        if points.ndim != 3 or points.shape[-1] != self.in_dim:
            raise ValueError(f"points must be (B, N, {self.in_dim}), got {tuple(points.shape)}")
        return self.shared(points)

    def pool(self, h: torch.Tensor, points: torch.Tensor, mask: torch.Tensor | None = None) -> torch.Tensor:
        """The shared MLP's per-point features (B, N, W) of ``points`` -> the feature (B,
        feature_dim). Apart from ``forward`` so that a head can also read the per-point features."""
        # max with indices, not amax: the same weight gradients (amax splits a tie's gradient
        # among equal points, max gives it to one; tied points have equal inputs, and ReLU's
        # zeros pass none), and the backward is a scatter of B x W values instead of amax's
        # passes over every point (21 % of a 256 x 160 update: BENCHMARKS.md, issue 11)
        if mask is not None:
            h = h.masked_fill(~mask.bool().unsqueeze(-1), float("-inf"))
            h = torch.nan_to_num(h.max(dim=1).values, neginf=0.0)
        else:
            h = h.max(dim=1).values
        out = self.head(h)
        if not self.centroids:
            return out
        with torch.autocast(points.device.type, enabled=False):  # a metre to 1 mm needs float32
            p = points.float()
            w = p[..., 3:] if mask is None else p[..., 3:] * mask.float().unsqueeze(-1)  # (B, N, C)
            c = torch.einsum("bnc,bnd->bcd", w, p[..., :3]) / w.sum(1).clamp_min(1.0).unsqueeze(-1)
        return torch.cat([out.float(), c.flatten(1)], dim=-1)
