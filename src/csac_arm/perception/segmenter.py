"""Part segmenter: a U-Net-style encoder-decoder with a MobileNetV2 encoder (paper Eq. 2).

The encoder is MobileNetV2's stack of inverted residual blocks (expand 1x1, depthwise
3x3, linear project 1x1, residual when the shape allows) with a width multiplier; the
decoder upsamples and fuses the encoder's skip features. Dropout sits before the
classifier and in the decoder so that Monte Carlo dropout (Eqs. 6-9) is possible.
Written in plain PyTorch (torchvision does not import beside the CPU wheel here).
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import torch
import torch.nn.functional as F
from torch import nn

from ..envs.objects import PART_CLASSES


@dataclass(frozen=True)
class SegmenterConfig:
    """Architecture of the segmenter."""

    width: float = 0.5
    """MobileNetV2 width multiplier (channels scale with it, rounded to multiples of 8)."""
    in_channels: int = 3
    """3 for RGB (the paper's Eq. 2), 4 for RGB-D (depth in metres appended)."""
    num_classes: int = len(PART_CLASSES)
    """Output classes (the six part classes)."""
    input_scale: float = 0.5
    """The frame is resized by this factor before the network (144 x 256 -> 72 x 128);
    logits are upsampled back to the frame size."""
    dropout: float = 0.2
    """Dropout probability in the decoder and before the classifier (MC dropout)."""
    decoder_channels: int = 32
    """Channels of every decoder stage."""

    def __post_init__(self):
        if self.in_channels not in (3, 4):
            raise ValueError(f"SegmenterConfig.in_channels must be 3 (RGB) or 4 (RGB-D), got {self.in_channels}")
        if not 0 < self.width <= 2 or not 0 < self.input_scale <= 1 or not 0 <= self.dropout < 1:
            raise ValueError(f"SegmenterConfig: invalid width/input_scale/dropout in {self}")


def _round8(x: float) -> int:
    return max(8, int(x + 4) // 8 * 8)


class ConvBNReLU(nn.Sequential):
    def __init__(self, cin: int, cout: int, k: int = 3, stride: int = 1, groups: int = 1):
        super().__init__(nn.Conv2d(cin, cout, k, stride, k // 2, groups=groups, bias=False), nn.BatchNorm2d(cout),
                         nn.ReLU6(inplace=True))


class InvertedResidual(nn.Module):
    """MobileNetV2 block: 1x1 expand -> 3x3 depthwise (stride) -> 1x1 linear projection."""

    def __init__(self, cin: int, cout: int, stride: int, expand: int):
        super().__init__()
        hidden = cin * expand
        layers = [] if expand == 1 else [ConvBNReLU(cin, hidden, 1)]
        layers += [ConvBNReLU(hidden, hidden, 3, stride, groups=hidden),
                   nn.Conv2d(hidden, cout, 1, bias=False), nn.BatchNorm2d(cout)]
        self.block = nn.Sequential(*layers)
        self.residual = stride == 1 and cin == cout

    def forward(self, x):
        return x + self.block(x) if self.residual else self.block(x)


# MobileNetV2's (expansion t, channels c, repeats n, stride s), up to stride 16; the
# 32x stage is dropped: at 72 x 128 input it would be 3 x 4 pixels.
_STAGES = ((1, 16, 1, 1), (6, 24, 2, 2), (6, 32, 3, 2), (6, 64, 4, 2), (6, 96, 3, 1))


class PartSegmenter(nn.Module):
    """x: (B, C, H, W) float in [0, 1] (RGB) [+ depth m] -> logits (B, num_classes, H, W)."""

    def __init__(self, cfg: SegmenterConfig = SegmenterConfig()):
        super().__init__()
        self.cfg = cfg
        c0 = _round8(32 * cfg.width)
        self.stem = ConvBNReLU(cfg.in_channels, c0, 3, 2)  # stride 2
        stages, skips, cin = [], [], c0
        for t, c, n, s in _STAGES:
            cout = _round8(c * cfg.width)
            blocks = [InvertedResidual(cin if i == 0 else cout, cout, s if i == 0 else 1, t) for i in range(n)]
            stages.append(nn.Sequential(*blocks))
            cin = cout
            skips.append(cout)
        self.stages = nn.ModuleList(stages)
        # Skip taps after the stride-2, -4, -8 stages; the bottom is stride 16.
        d = cfg.decoder_channels
        self.lateral = nn.ModuleList([nn.Conv2d(skips[i], d, 1) for i in (0, 1, 2)])
        self.bottom = nn.Conv2d(skips[4], d, 1)
        self.fuse = nn.ModuleList([ConvBNReLU(d, d, 3, groups=1) for _ in range(3)])
        self.dropout = nn.Dropout2d(cfg.dropout)
        self.head = nn.Conv2d(d, cfg.num_classes, 1)

    def encode(self, x: torch.Tensor) -> list[torch.Tensor]:
        """x: (B, C, H, W) frame-size input -> [skips at /2, /4, /8 of the network input, bottom at /16]."""
        if self.cfg.input_scale != 1.0:
            x = F.interpolate(x, scale_factor=self.cfg.input_scale, mode="bilinear", align_corners=False)
        feats = []
        h = self.stem(x)
        for i, stage in enumerate(self.stages):
            h = stage(h)
            if i in (0, 1, 2):
                feats.append(h)
        return feats + [h]

    def trunk(self, x: torch.Tensor) -> torch.Tensor:
        """x: (B, C, H, W) -> decoder features (B, d, h/2, w/2), before the classifier."""
        return self.decode_trunk(self.encode(x))

    def decode_trunk(self, feats: list[torch.Tensor]) -> torch.Tensor:
        """Encoder features -> decoder features (B, d, h/2, w/2), before the classifier."""
        y = self.bottom(feats[3])
        for i in (2, 1, 0):  # top-down: upsample, add the lateral skip, fuse
            skip = self.lateral[i](feats[i])
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False) + skip
            y = self.fuse[i](self.dropout(y))
        return y

    def classify(self, y: torch.Tensor, keep: torch.Tensor | None = None,
                 flip: torch.Tensor | None = None) -> torch.Tensor:
        """Decoder features -> logits (B, num_classes, h, w) at the network's input resolution;
        ``keep`` (B, d, 1, 1; 0 or 1/(1-p)): a given Monte Carlo dropout mask (channel-wise,
        as dropout2d) at the classifier's input instead of the module's dropout (which eval
        mode turns off); ``flip`` (B,) bool: mirror these rows' logits (undoing a flipped
        input), before the upsampling, which commutes with it exactly."""
        y = self.dropout(y) if keep is None else y * keep.to(y)
        logits = self.head(y)
        if flip is not None:
            logits = torch.where(flip.to(y.device)[:, None, None, None], logits.flip(-1), logits)
        return self.upsample_logits(logits)

    @staticmethod
    def upsample_logits(logits: torch.Tensor) -> torch.Tensor:
        """Classifier logits at the decoder's resolution -> the network input's (undoes the stem's stride)."""
        return F.interpolate(logits, scale_factor=2.0, mode="bilinear", align_corners=False)

    def decode(self, feats: list[torch.Tensor]) -> torch.Tensor:
        """Encoder features -> logits (B, num_classes, h, w) at the network's input resolution."""
        return self.classify(self.decode_trunk(feats))

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x: (B, C, H, W) -> logits (B, num_classes, H, W) at the frame's size."""
        logits = self.decode(self.encode(x))
        if logits.shape[-2:] == x.shape[-2:]:
            return logits
        return F.interpolate(logits, size=x.shape[-2:], mode="bilinear", align_corners=False)

    def config_dict(self) -> dict:
        return asdict(self.cfg)


def frames_to_input(rgb: torch.Tensor, depth: torch.Tensor | None, in_channels: int) -> torch.Tensor:
    """rgb: (B, H, W, 3) uint8, depth: (B, H, W) float m -> (B, C, H, W) float network input."""
    x = rgb.permute(0, 3, 1, 2).float() / 255.0
    if in_channels == 4:
        if depth is None:
            raise ValueError("an RGB-D segmenter needs the depth frame")
        x = torch.cat([x, depth.unsqueeze(1).clamp(0, 3.0)], dim=1)
    return x
