"""What a real camera adds to the simulator's frames (the paper's future work), for
robustness evaluations of camera policies: depth noise, a colour and illumination shift,
and part masks eroded at their borders.

Applied by ``PartPointCloudWrapper`` to each frame before segmentation and lifting; the
noise follows the wrapper's episode seed, so that an evaluation is repeatable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraPerturbation:
    """One perturbation condition (all zero: the simulator's frames as they are)."""

    depth_noise: float = 0.0
    """Std (m) of Gaussian noise on each depth pixel, scaled by (depth / 1 m)^2 as a stereo
    camera's error grows (D435: about 2 mm at 1 m); at the hand camera's 0.1-0.6 m a setting
    of 0.01 is 0.1-3.6 mm."""
    colour_shift: float = 0.0
    """Illumination change: each episode draws a gain in [1 - s, 1 + s] and a per-channel
    offset in [-s, s] x 255 (white balance), applied to every RGB frame."""
    mask_erosion: int = 0
    """Pixels removed from the border of every part's mask (its points become 'other'):
    a segmenter that under-segments thin parts such as handles."""

    def __post_init__(self):
        if self.depth_noise < 0 or not 0 <= self.colour_shift < 1 or self.mask_erosion < 0:
            raise ValueError(f"need depth_noise >= 0, 0 <= colour_shift < 1, mask_erosion >= 0, got {self}")

    @property
    def active(self) -> bool:
        return bool(self.depth_noise or self.colour_shift or self.mask_erosion)

    def episode(self, rng: np.random.Generator) -> tuple[float, np.ndarray]:
        """This episode's colour gain and offsets (3,)."""
        s = self.colour_shift
        return float(rng.uniform(1 - s, 1 + s)), rng.uniform(-s, s, size=3) * 255.0

    def rgb(self, rgb: np.ndarray, gain: float, offset: np.ndarray) -> np.ndarray:
        if not self.colour_shift:
            return rgb
        return np.clip(rgb.astype(np.float32) * gain + offset, 0, 255).astype(np.uint8)

    def depth(self, depth: np.ndarray, far: float, rng: np.random.Generator) -> np.ndarray:
        if not self.depth_noise:
            return depth
        noisy = depth + rng.normal(size=depth.shape) * self.depth_noise * depth**2
        return np.where(depth >= far, depth, np.maximum(noisy, 1e-3)).astype(depth.dtype)

    def labels(self, labels: np.ndarray, other: int) -> np.ndarray:
        """The label map with every part's mask eroded by ``mask_erosion`` pixels (a pixel
        keeps its part only if its whole (2k + 1)^2 neighbourhood has that part)."""
        k = self.mask_erosion
        if not k:
            return labels
        h, w = labels.shape
        padded = np.pad(labels, k, mode="edge")
        keep = np.ones(labels.shape, bool)
        for dy in range(2 * k + 1):
            for dx in range(2 * k + 1):
                keep &= padded[dy:dy + h, dx:dx + w] == labels
        return np.where(keep, labels, other)
