"""PointNet encoder (paper Table 2): shared MLP (64, 128, 256) -> max pool -> FC 256 -> 128."""

from __future__ import annotations

from itertools import islice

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
        points = self._checked(points)
        x = points
        if mask is not None:
            # a masked point becomes a copy of its cloud's first real point before the MLP: a
            # duplicate leaves the max as it is, and no pass over the (B, N, W) features masks them
            m = mask.bool()
            first = m.float().argmax(dim=1)  # 0 in a cloud with no real point (its feature is 0)
            x = torch.where(m.unsqueeze(-1), points, points[torch.arange(points.shape[0], device=points.device), first]
                            .unsqueeze(1))
        # the shared MLP's last ReLU runs after the pool, on (B, W) instead of (B, N, W): ReLU is
        # monotone, so max_i relu(h_i) = relu(max_i h_i), values and gradients alike
        for layer in islice(self.shared, len(self.shared) - 1):  # not shared[:-1]: a new Sequential per call
            x = layer(x)
        return self.pool(x, points, mask, masked_points_copied=mask is not None)

    def point_features(self, points: torch.Tensor) -> torch.Tensor:
        """(B, N, D) points -> the shared MLP's per-point features (B, N, point_dim)."""
        return self.shared(self._checked(points))

    def _checked(self, points: torch.Tensor) -> torch.Tensor:
        if points.ndim != 3 or points.shape[-1] != self.in_dim:
            raise ValueError(f"points must be (B, N, {self.in_dim}), got {tuple(points.shape)}")
        return points

    def pool(self, h: torch.Tensor, points: torch.Tensor, mask: torch.Tensor | None = None,
             masked_points_copied: bool = False) -> torch.Tensor:
        """The shared MLP's per-point features (B, N, W) of ``points``, after its last ReLU
        (``point_features``) or before it, -> the feature (B, feature_dim). Apart from
        ``forward`` so that a head can also read the per-point features. ``masked_points_copied``:
        h's masked rows are those of real points of the same cloud (``forward``), so only a cloud
        with none needs the mask here."""
        # max with indices, not amax: the same weight gradients (amax splits a tie's gradient
        # among equal points, max gives it to one; tied points have equal inputs), and the
        # backward is a scatter of B x W values instead of amax's passes over every point
        # (BENCHMARKS.md, issue 11)
        if mask is not None and not masked_points_copied:  # masked points at -inf
            off = torch.zeros(mask.shape, dtype=h.dtype, device=h.device).masked_fill_(~mask.bool(), float("-inf"))
            h = h + off.unsqueeze(-1)
        h = h.max(dim=1).values
        if mask is not None:
            h = torch.where(mask.bool().any(dim=1, keepdim=True), h, torch.zeros((), dtype=h.dtype, device=h.device))
        h = torch.relu(h)  # the last ReLU; a second one on point_features' output changes nothing
        out = self.head(h)
        if not self.centroids:
            return out
        with torch.autocast(points.device.type, enabled=False):  # a metre to 1 mm needs float32
            p = points.float()
            w = p[..., 3:] if mask is None else p[..., 3:] * mask.float().unsqueeze(-1)  # (B, N, C)
            c = torch.einsum("bnc,bnd->bcd", w, p[..., :3]) / w.sum(1).clamp_min(1.0).unsqueeze(-1)
        return torch.cat([out.float(), c.flatten(1)], dim=-1)
