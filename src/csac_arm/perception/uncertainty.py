"""Segmentation uncertainty (paper Eqs. 6-9): K stochastic passes, mean softmax, entropy.

The K passes combine Monte Carlo dropout with test-time augmentation (horizontal flip,
undone on the output, and colour jitter). For speed on a CPU the K passes share
``n_aug`` distinct augmented inputs: encoder and decoder run once per augmented input,
and the K passes differ by their dropout mask at the classifier's input (last-layer MC
dropout: K / n_aug masks per input), all batched. Probabilities are averaged at the
network's resolution and upsampled once.
"""

from __future__ import annotations

import math

import numpy as np
import torch
import torch.nn.functional as F

from ..common.precision import resolve_precision
from .segmenter import PartSegmenter, frames_to_input


def normalised_entropy(probs: torch.Tensor, dim: int = 0, eps: float = 1e-12) -> torch.Tensor:
    """Predictive entropy (Eq. 8) of class probabilities along ``dim``, divided by log(C)
    so that it lies in [0, 1]: 1 for a uniform distribution, 0 for a one-hot."""
    c = probs.shape[dim]
    h = -(probs * torch.log(probs.clamp_min(eps))).sum(dim=dim)
    return (h / math.log(c)).clamp(0.0, 1.0)


class UncertainSegmenter:
    """Segmenter plus K-pass uncertainty. ``__call__(rgb, depth)`` on one frame returns
    (labels (H, W) int64, uncertainty (H, W) float in [0, 1], mean probs (C, H, W))."""

    def __init__(self, model: PartSegmenter, k: int = 10, n_aug: int = 2, jitter: float = 0.1, seed: int = 0,
                 precision: str = "fp32"):
        if k < 1 or n_aug < 1 or n_aug > k:
            raise ValueError(f"need 1 <= n_aug <= k, got k={k}, n_aug={n_aug}")
        self.model, self.k, self.n_aug, self.jitter = model.eval(), k, n_aug, jitter
        # 'bf16': the network under bfloat16 autocast; softmax, mean and entropy in float32.
        self.precision = resolve_precision(precision, str(next(model.parameters()).device))
        self.gen = torch.Generator().manual_seed(seed)

    def reseed(self, seed: int) -> None:
        """Restart the augmentation and dropout stream (the wrapper: at every seeded reset, so
        that an episode's masks follow its seed, whatever ran before in the process)."""
        self.gen.manual_seed(seed)

    def augment(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (1, C, H, W) -> (n_aug, C, H, W) augmented inputs and their flip flags (n_aug,)."""
        flips = torch.arange(self.n_aug) % 2 == 1
        xs = x.repeat(self.n_aug, 1, 1, 1)
        if self.jitter > 0 and self.n_aug > 1:  # brightness and contrast jitter on RGB (pass 0 is clean)
            b = 1 + self.jitter * (2 * torch.rand(self.n_aug, 1, 1, 1, generator=self.gen) - 1)
            c = 1 + self.jitter * (2 * torch.rand(self.n_aug, 1, 1, 1, generator=self.gen) - 1)
            b[0], c[0] = 1.0, 1.0
            rgb = xs[:, :3]
            mean = rgb.mean(dim=(1, 2, 3), keepdim=True)
            xs = torch.cat([(((rgb - mean) * c + mean) * b).clamp(0, 1), xs[:, 3:]], dim=1)  # depth untouched
        xs[flips] = xs[flips].flip(-1)
        return xs, flips

    @torch.inference_mode()
    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """x: (1, C, H, W) -> mean softmax (C, H, W) over the K passes (Eq. 7)."""
        xs, flips = self.augment(x)
        reps = [self.k // self.n_aug + (1 if i < self.k % self.n_aug else 0) for i in range(self.n_aug)]
        index = torch.repeat_interleave(torch.arange(self.n_aug), torch.tensor(reps))
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.precision == "bf16"):
            trunk = self.model.decode_trunk(self.model.encode(xs))  # (n_aug, d, h/2, w/2)
            # (K, C, h, w): one dropout mask per pass, drawn from this object's generator
            logits = self.model.classify(trunk[index], mc_generator=self.gen)
        logits = logits.float()
        pass_flip = flips[index]
        logits[pass_flip] = logits[pass_flip].flip(-1)  # undo the flip on the output
        probs = F.softmax(logits, dim=1).mean(dim=0, keepdim=True)
        return F.interpolate(probs, size=x.shape[-2:], mode="bilinear", align_corners=False)[0]

    def __call__(self, rgb: np.ndarray, depth: np.ndarray | None = None):
        if rgb.ndim != 3 or rgb.shape[-1] != 3:
            raise ValueError(f"rgb must be (H, W, 3), got shape {rgb.shape}")
        d = None if depth is None else torch.as_tensor(depth)[None]
        x = frames_to_input(torch.as_tensor(rgb)[None], d, self.model.cfg.in_channels)
        probs = self.probabilities(x)
        p = probs.numpy()
        return p.argmax(axis=0), normalised_entropy(probs).numpy(), p  # NumPy's argmax over the class axis is fast
