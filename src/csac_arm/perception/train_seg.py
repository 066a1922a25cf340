"""Train and evaluate the part segmenter on CPU (paper Table 7 metrics).

Training: cross-entropy with class weights (pixel frequency to the power -1/4, so
that small handles count), Adam, cosine learning-rate decay, augmentation
(horizontal flip, brightness/contrast/hue-ish channel jitter, small shifts).
Checkpoints are written atomically every epoch; re-running the same command resumes.
Evaluation: per-class IoU and F1 and the overall figures with micro reduction over
the six classes (as in the paper's Table 7 notes), a confusion matrix, and a PNG of
predictions over RGB frames.
"""

from __future__ import annotations

import io
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from ..common.io import atomic_write_bytes, atomic_write_json
from ..common.seeding import seed_everything
from ..envs.objects import PART_CLASSES
from .data import load_shards
from .loading import load_segmenter
from .segmenter import PartSegmenter, SegmenterConfig, frames_to_input


@dataclass(frozen=True)
class SegTrainConfig:
    """Segmenter training settings."""

    epochs: int = 12
    """Passes over the training shards."""
    batch_size: int = 32
    """Frames per gradient step."""
    lr: float = 3e-3
    """Adam learning rate at the start (cosine decay to 5 % of it)."""
    weight_decay: float = 1e-4
    """Adam weight decay."""
    seed: int = 0
    """Seed of the shuffling, augmentation and initialisation."""
    class_weight_power: float = 0.25
    """Class weights freq^-power: 0.5 raised handle recall but cost handle IoU (false
    positives on doors and cabinets); 0.25 balances the two."""
    threads: int | None = None
    """torch CPU threads; None keeps the process's (``csac-arm --threads``, default one per core)."""


def augment(x: torch.Tensor, gen: torch.Generator) -> tuple[torch.Tensor, torch.Tensor | None]:
    """x: (B, C, H, W) in [0, 1] (+ depth); returns the augmented batch and the flip mask."""
    b = x.shape[0]
    flip = torch.rand(b, generator=gen) < 0.5
    x = x.clone()
    x[flip] = x[flip].flip(-1)
    rgb = x[:, :3]
    gain = 1 + 0.25 * (2 * torch.rand(b, 3, 1, 1, generator=gen) - 1)  # per-channel colour jitter
    bright = 0.15 * (2 * torch.rand(b, 1, 1, 1, generator=gen) - 1)
    mean = rgb.mean(dim=(1, 2, 3), keepdim=True)
    contrast = 1 + 0.3 * (2 * torch.rand(b, 1, 1, 1, generator=gen) - 1)
    x[:, :3] = (((rgb - mean) * contrast + mean) * gain + bright).clamp(0, 1)
    return x, flip


def class_weights(seg: np.ndarray, n: int, power: float) -> torch.Tensor:
    """Cross-entropy weights freq^-power, normalised to mean 1."""
    freq = np.bincount(seg.reshape(-1), minlength=n).astype(np.float64)
    w = np.maximum(freq / freq.sum(), 1e-6) ** -power
    return torch.tensor(w / w.mean(), dtype=torch.float32)


def save_checkpoint(path: Path, model, opt, epoch: int, seg_cfg: SegmenterConfig, train_cfg: SegTrainConfig,
                    history: list, extra: dict | None = None) -> None:
    buf = io.BytesIO()
    torch.save(dict(model=model.state_dict(), optimizer=opt.state_dict() if opt is not None else None, epoch=epoch,
                    segmenter_config=asdict(seg_cfg), train_config=asdict(train_cfg), history=history,
                    extra=extra or {}), buf)
    atomic_write_bytes(path, buf.getvalue())


def ship_segmenter(checkpoint: str | Path, out: str | Path) -> dict:
    """A deployable copy of a train-seg checkpoint: the weights, architecture, training
    settings and loss history, without the optimiser state (a third of the size)."""
    ckpt = torch.load(checkpoint, map_location="cpu", weights_only=True)
    missing = [k for k in ("model", "segmenter_config") if k not in ckpt]
    if missing:
        raise ValueError(f"{checkpoint} is not a train-seg checkpoint (it lacks {missing})")
    ckpt["optimizer"] = None
    buf = io.BytesIO()
    torch.save(ckpt, buf)
    atomic_write_bytes(Path(out), buf.getvalue())
    return dict(epoch=ckpt.get("epoch"), segmenter_config=ckpt["segmenter_config"], bytes=len(buf.getvalue()))


def train_segmenter(data_dir: str | Path, out: str | Path, seg_cfg: SegmenterConfig = SegmenterConfig(),
                    cfg: SegTrainConfig = SegTrainConfig(), progress: bool = True) -> dict:
    """Train on ``data_dir/train``; checkpoint to ``out`` (resumes from it when present)."""
    if cfg.threads is not None:
        torch.set_num_threads(cfg.threads)
    seed_everything(cfg.seed)
    out = Path(out)
    data = load_shards(Path(data_dir) / "train")
    n = data["rgb"].shape[0]
    model = PartSegmenter(seg_cfg)
    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    start, history = 0, []
    if out.exists():
        ckpt = torch.load(out, map_location="cpu", weights_only=True)
        if ckpt["segmenter_config"] != asdict(seg_cfg):
            raise ValueError(f"checkpoint {out} has architecture {ckpt['segmenter_config']}, not {asdict(seg_cfg)}; "
                             "use another --out or the same architecture")
        model.load_state_dict(ckpt["model"])
        opt.load_state_dict(ckpt["optimizer"])
        start, history = ckpt["epoch"], ckpt["history"]
    weights = class_weights(data["seg"], seg_cfg.num_classes, cfg.class_weight_power)
    steps_per_epoch = math.ceil(n / cfg.batch_size)
    total = cfg.epochs * steps_per_epoch
    rgb, depth, seg = torch.from_numpy(data["rgb"]), torch.from_numpy(data["depth"].astype(np.float32)), \
        torch.from_numpy(data["seg"].astype(np.int64))
    for epoch in range(start, cfg.epochs):
        gen = torch.Generator().manual_seed(cfg.seed * 1000 + epoch)  # epoch-seeded: resume gives the same batches
        order = torch.randperm(n, generator=gen)
        model.train()
        t0, losses = time.perf_counter(), []
        bar = tqdm(range(steps_per_epoch), desc=f"train-seg epoch {epoch + 1}/{cfg.epochs}", disable=not progress)
        for step in bar:
            idx = order[step * cfg.batch_size:(step + 1) * cfg.batch_size]
            x = frames_to_input(rgb[idx], depth[idx], seg_cfg.in_channels)
            y = seg[idx]
            x, flip = augment(x, gen)
            y = y.clone()
            y[flip] = y[flip].flip(-1)
            it = epoch * steps_per_epoch + step
            for g in opt.param_groups:  # cosine decay to 5 %
                g["lr"] = cfg.lr * (0.05 + 0.95 * 0.5 * (1 + math.cos(math.pi * it / total)))
            loss = F.cross_entropy(model(x), y, weight=weights)
            if not torch.isfinite(loss):
                raise FloatingPointError(f"segmenter loss became {loss.item()} at epoch {epoch}, step {step}")
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            losses.append(loss.item())
            bar.set_postfix(loss=f"{np.mean(losses[-20:]):.3f}")
        history.append(dict(epoch=epoch + 1, loss=float(np.mean(losses)), seconds=time.perf_counter() - t0))
        save_checkpoint(out, model, opt, epoch + 1, seg_cfg, cfg, history)
    return dict(checkpoint=str(out), history=history, frames=n)


def confusion(pred: np.ndarray, true: np.ndarray, n: int) -> np.ndarray:
    """Confusion matrix (n, n): rows true class, columns predicted."""
    return np.bincount(true.reshape(-1).astype(np.int64) * n + pred.reshape(-1), minlength=n * n).reshape(n, n)


def metrics_from_confusion(cm: np.ndarray) -> dict:
    """Per-class IoU and F1, and the overall micro figures (pooled TP/FP/FN over classes)."""
    tp = np.diag(cm).astype(np.float64)
    fp = cm.sum(0) - tp
    fn = cm.sum(1) - tp
    with np.errstate(invalid="ignore", divide="ignore"):
        iou = np.where(tp + fp + fn > 0, tp / (tp + fp + fn), np.nan)
        f1 = np.where(2 * tp + fp + fn > 0, 2 * tp / (2 * tp + fp + fn), np.nan)
    micro_iou = tp.sum() / (tp.sum() + fp.sum() + fn.sum())
    micro_f1 = 2 * tp.sum() / (2 * tp.sum() + fp.sum() + fn.sum())
    return dict(per_class={c: dict(iou=float(iou[i]), f1=float(f1[i])) for i, c in enumerate(PART_CLASSES)},
                micro_iou=float(micro_iou), micro_f1=float(micro_f1),
                mean_iou=float(np.nanmean(iou)), mean_f1=float(np.nanmean(f1)))


@torch.inference_mode()
def evaluate_segmenter(weights: str | Path, data_dir: str | Path, out_dir: str | Path, batch: int = 32,
                       progress: bool = True, precision: str = "fp32") -> dict:
    """Metrics on ``data_dir/val`` (held-out instances); writes metrics JSON, confusion and prediction PNGs.
    ``precision`` 'bf16' runs the network under bfloat16 autocast (the accuracy check of that path)."""
    model = load_segmenter(weights)
    data = load_shards(Path(data_dir) / "val")
    n, c = data["rgb"].shape[0], model.cfg.num_classes
    cm = np.zeros((c, c), dtype=np.int64)
    preds = []
    for s in tqdm(range(0, n, batch), desc="eval-seg", disable=not progress):
        x = frames_to_input(torch.from_numpy(data["rgb"][s:s + batch]),
                            torch.from_numpy(data["depth"][s:s + batch].astype(np.float32)), model.cfg.in_channels)
        with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            p = model(x).float().argmax(1).numpy()
        cm += confusion(p, data["seg"][s:s + batch], c)
        if s == 0:
            preds = p[:8]
    res = dict(weights=str(weights), frames=n, precision=precision, **metrics_from_confusion(cm), confusion=cm.tolist())
    out_dir = Path(out_dir)
    atomic_write_json(out_dir / "seg_metrics.json", res)
    _plot(out_dir, cm, data["rgb"][:8], data["seg"][:8], preds)
    return res


def _plot(out_dir: Path, cm: np.ndarray, rgb, true, pred) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    norm = cm / np.maximum(cm.sum(1, keepdims=True), 1)
    fig, ax = plt.subplots(figsize=(5.5, 4.5))
    im = ax.imshow(norm, cmap="Blues", vmin=0, vmax=1)
    ax.set_xticks(range(len(PART_CLASSES)), PART_CLASSES, rotation=45, ha="right")
    ax.set_yticks(range(len(PART_CLASSES)), PART_CLASSES)
    for i in range(len(PART_CLASSES)):
        for j in range(len(PART_CLASSES)):
            ax.text(j, i, f"{norm[i, j]:.2f}", ha="center", va="center", fontsize=7,
                    color="white" if norm[i, j] > 0.5 else "black")
    ax.set_xlabel("predicted")
    ax.set_ylabel("true")
    ax.set_title("segmenter confusion (held-out, row-normalised)")
    fig.colorbar(im)
    fig.tight_layout()
    fig.savefig(out_dir / "seg_confusion.png", dpi=120)
    plt.close(fig)

    palette = np.array([[230, 25, 75], [60, 180, 75], [0, 130, 200], [245, 130, 48], [145, 30, 180],
                        [128, 128, 128]], dtype=np.float32)
    rows = []
    for img, t, p in zip(rgb, true, pred):
        over = lambda lab, img=img: (0.45 * img + 0.55 * palette[lab]).astype(np.uint8)  # noqa: E731
        rows.append(np.concatenate([img, over(t), over(p)], axis=1))
    fig, ax = plt.subplots(figsize=(9, 1.2 * len(rows)))
    ax.imshow(np.concatenate(rows, axis=0))
    ax.axis("off")
    ax.set_title("RGB | ground truth | prediction   (" + ", ".join(
        f"{c}" for c in PART_CLASSES) + ": red, green, blue, orange, purple, grey)", fontsize=8)
    fig.tight_layout()
    fig.savefig(out_dir / "seg_predictions.png", dpi=110)
    plt.close(fig)
