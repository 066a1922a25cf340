"""Loading the shipped perception weights (the segmenter, the frozen PointNet encoder):
kept apart from the training code so that the observation pipeline imports no trainer."""

from __future__ import annotations

from pathlib import Path

import torch

from . import WEIGHTS_DIR
from .pointnet import PointNet
from .segmenter import PartSegmenter, SegmenterConfig

DEFAULT_WEIGHTS = WEIGHTS_DIR / "segmenter.pt"
"""The shipped segmenter (`csac-arm perception train-seg`)."""
DEFAULT_ENCODER = WEIGHTS_DIR / "pointnet_encoder.pt"
"""The shipped frozen PointNet encoder (`csac-arm perception pretrain`)."""


def segmenter_path(name: str | Path = "") -> Path:
    """A segmenter weights file: '' the shipped one, a file that exists, or the name of a
    file in the shipped weights folder (so that a run's config holds no machine's path)."""
    if not str(name):
        return DEFAULT_WEIGHTS
    path = Path(name)
    if not path.is_file() and path.parent == Path(".") and (WEIGHTS_DIR / path).is_file():
        return WEIGHTS_DIR / path
    return path


def load_segmenter(path: str | Path = DEFAULT_WEIGHTS) -> PartSegmenter:
    """The trained segmenter in eval mode; a clear error if the file is missing or corrupt."""
    path = segmenter_path(path)
    if not path.is_file():
        raise FileNotFoundError(f"segmenter weights {path} not found: train them with "
                                f"`csac-arm perception make-data` then `csac-arm perception train-seg`")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        model = PartSegmenter(SegmenterConfig(**ckpt["segmenter_config"]))
        model.load_state_dict(ckpt["model"])
    except Exception as err:
        raise ValueError(f"segmenter weights {path} are corrupt or from another architecture ({err}); "
                         f"re-train with `csac-arm perception train-seg`") from err
    return model.eval()


def load_encoder(path: str | Path = DEFAULT_ENCODER) -> PointNet:
    """The frozen pretrained PointNet (eval mode, no gradients)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"encoder weights {path} not found: make them with `csac-arm perception pretrain`")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
        net = PointNet(ckpt["in_dim"])
        net.load_state_dict(ckpt["encoder"])
    except Exception as err:
        raise ValueError(f"encoder weights {path} are corrupt or from another architecture ({err}); "
                         f"re-make them with `csac-arm perception pretrain`") from err
    for p in net.parameters():
        p.requires_grad_(False)
    return net.eval()
