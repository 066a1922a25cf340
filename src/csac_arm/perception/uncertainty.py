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


def first_argmax(probs: torch.Tensor) -> torch.Tensor:
    """The class index of the largest probability per pixel, (C, H, W) -> (H, W) int64, the
    first on ties (NumPy's argmax over axis 0, in about 0.7 of its time on the camera's
    frame: one pass per class over contiguous planes instead of a strided reduction)."""
    best, labels = probs[0].clone(), torch.zeros(probs.shape[1:], dtype=torch.int64)
    for c in range(1, probs.shape[0]):
        labels.masked_fill_(probs[c] > best, c)
        torch.maximum(best, probs[c], out=best)
    return labels


BACKENDS = ("onnx", "torch")
"""How the encoder and decoder run: 'onnx' (their graph exported once and run by ONNX
Runtime: the segmentation stage 7.6 against 12.7 ms at K = 10 here, BENCHMARKS.md) or 'torch' (eager; the
only one under bfloat16 or off the CPU). The classifier's K dropout passes, the softmax
and the upsampling stay in PyTorch (ONNX Runtime's resize was slower than PyTorch's)."""


def mean_probs(model: PartSegmenter, trunk: torch.Tensor, reps: list[int], keep: torch.Tensor,
               flips: torch.Tensor, size: tuple[int, int]) -> torch.Tensor:
    """The K passes (Eq. 7) from the decoder features ``trunk`` (n_aug, d, h/2, w/2) of the
    augmented inputs: input a serves ``reps[a]`` consecutive passes, pass k with the channel
    dropout mask ``keep[k]`` (K, d, 1, 1; 0 or 1/(1-p)) at the classifier's input, and input
    a's logits are un-flipped if ``flips[a]``; returns the mean softmax (1, C, H, W)
    upsampled to ``size``. The classifier is a 1x1 convolution, so a mask on its input
    channels is a mask on its weight's columns: each input's passes are one matrix product
    with the K masked weights stacked (the same sums as ``model.classify`` per pass, without
    gathering K copies of the features; tests/test_perception.py checks the two agree)."""
    n, d, h, w = trunk.shape
    weight, bias = model.head.weight.reshape(-1, d), model.head.bias
    c, keep = weight.shape[0], keep.to(weight.device)  # the masks are drawn on the CPU generator
    logits, k0 = [], 0
    for a in range(n):
        r = reps[a]
        masked = (keep[k0:k0 + r].reshape(r, 1, d) * weight).reshape(r * c, d)
        la = torch.addmm(bias.repeat(r)[:, None], masked, trunk[a].reshape(d, h * w)).reshape(r, c, h, w)
        logits.append(la.flip(-1) if flips[a] else la)  # flipping commutes with the upsampling exactly
        k0 += r
    up = model.upsample_logits(torch.cat(logits)).float()  # (K, C, h, w)
    torch.softmax(up, dim=1, out=up)  # in place: the same values, one pass fewer over K maps
    return F.interpolate(up.mean(dim=0, keepdim=True), size=size, mode="bilinear", align_corners=False)


class _Trunk(torch.nn.Module):
    """Encoder and decoder up to the classifier, as a module for the ONNX export."""

    def __init__(self, model: PartSegmenter):
        super().__init__()
        self.model = model

    def forward(self, xs):
        return self.model.trunk(xs)


class OnnxTrunk:
    """A segmenter's encoder and decoder exported to ONNX (in memory, about 2 s, at the
    segmenter's first frame) and run by ONNX Runtime on one thread.
    The session holds the weights of that moment: a segmenter whose weights change later
    (training) must use the 'torch' backend."""

    def __init__(self, model: PartSegmenter, example: torch.Tensor):
        import io
        import warnings

        import onnxruntime as ort

        # The exporter restores the exported module's mode when done: a fresh wrapper is in
        # training mode, and restoring it would leave the segmenter's batch norms training.
        buf = io.BytesIO()
        with warnings.catch_warnings():  # the TorchScript exporter's deprecation notice
            warnings.simplefilter("ignore")
            torch.onnx.export(_Trunk(model).eval(), (example,), buf, opset_version=17, dynamo=False, input_names=["xs"],
                              output_names=["trunk"], dynamic_axes={"xs": {0: "n", 2: "h", 3: "w"},
                                                                    "trunk": {0: "n", 2: "h2", 3: "w2"}})
        opts = ort.SessionOptions()
        # One thread: on this network's small convolutions a second worker that does not spin
        # costs more to wake than it saves (4.2-4.3 against 3.6-4.0 ms a call on the 2-core
        # EPYC, BENCHMARKS.md); spinning ones are faster (2.4 ms) but take a core between calls
        # from the simulator and the learner, which is why spinning is off.
        opts.intra_op_num_threads, opts.inter_op_num_threads = 1, 1
        opts.add_session_config_entry("session.intra_op.allow_spinning", "0")
        self.session = ort.InferenceSession(buf.getvalue(), opts, providers=["CPUExecutionProvider"])

    def __call__(self, xs: torch.Tensor) -> torch.Tensor:
        return torch.from_numpy(self.session.run(None, {"xs": xs.numpy()})[0])


class UncertainSegmenter:
    """Segmenter plus K-pass uncertainty. ``__call__(rgb, depth)`` on one frame returns
    (labels (H, W) int64, uncertainty (H, W) float in [0, 1], mean probs (C, H, W))."""

    def __init__(self, model: PartSegmenter, k: int = 10, n_aug: int = 2, jitter: float = 0.1, seed: int = 0,
                 precision: str = "fp32", backend: str = "onnx"):
        if k < 1 or n_aug < 1 or n_aug > k:
            raise ValueError(f"need 1 <= n_aug <= k, got k={k}, n_aug={n_aug}")
        if backend not in BACKENDS:
            raise ValueError(f"unknown segmenter backend {backend!r}; known: {BACKENDS}")
        self.model, self.k, self.n_aug, self.jitter = model.eval(), k, n_aug, jitter
        # 'bf16': the network under bfloat16 autocast; softmax, mean and entropy in float32.
        self.precision = resolve_precision(precision, str(next(model.parameters()).device))
        on_cpu = next(model.parameters()).device.type == "cpu"
        self.backend = "onnx" if backend == "onnx" and self.precision == "fp32" and on_cpu else "torch"
        self._onnx: OnnxTrunk | None = None
        self.gen = torch.Generator().manual_seed(seed)

    def reseed(self, seed: int) -> None:
        """Restart the augmentation and dropout stream (the wrapper: at every seeded reset, so
        that an episode's masks follow its seed, whatever ran before in the process)."""
        self.gen.manual_seed(seed)

    def augment(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """x: (1, C, H, W) -> (n_aug, C, H, W) augmented inputs and their flip flags (n_aug,):
        input 0 is the clean frame, every other one is flipped; inputs 1.. get brightness b
        and contrast c jitter on RGB, ((rgb - mean) c + mean) b clamped to [0, 1] (depth untouched)."""
        n = self.n_aug
        flips = torch.arange(n) % 2 == 1
        xs = torch.empty((n, *x.shape[1:]), dtype=x.dtype, device=x.device)
        xs[0] = x[0]
        if n == 1:
            return xs, flips
        jitter = self.jitter > 0
        if jitter:  # one stream: input 0's draws are made and unused
            b = 1 + self.jitter * (2 * torch.rand(n, generator=self.gen) - 1)
            c = 1 + self.jitter * (2 * torch.rand(n, generator=self.gen) - 1)
            mean = x[:, :3].mean(dim=(1, 2, 3))[0]  # the frame's, so every input's
        flipped = x[0].flip(-1)  # the jitter is per pixel and its mean over the frame: it commutes with the flip
        for a in range(1, n):
            src = flipped if flips[a] else x[0]
            if not jitter:
                xs[a] = src
                continue
            rgb = xs[a, :3]  # written in place: about 3x fewer passes over the frame than out-of-place
            torch.sub(src[:3], mean, out=rgb)
            rgb.mul_(c[a]).add_(mean).mul_(b[a]).clamp_(0, 1)
            xs[a, 3:] = src[3:]
        return xs, flips

    @torch.inference_mode()
    def probabilities(self, x: torch.Tensor) -> torch.Tensor:
        """x: (1, C, H, W) -> mean softmax (C, H, W) over the K passes (Eq. 7)."""
        xs, flips = self.augment(x)
        reps = [self.k // self.n_aug + (1 if i < self.k % self.n_aug else 0) for i in range(self.n_aug)]
        # one dropout mask per pass (channel-wise, as dropout2d), drawn from this object's generator
        p = self.model.cfg.dropout
        keep = (torch.rand(self.k, self.model.cfg.decoder_channels, 1, 1, generator=self.gen) >= p).float() / (1 - p)
        if self.backend == "onnx":
            if self._onnx is None:
                self._onnx = OnnxTrunk(self.model, xs)
            trunk = self._onnx(xs)
        with torch.autocast(x.device.type, dtype=torch.bfloat16, enabled=self.precision == "bf16"):
            if self.backend == "torch":
                trunk = self.model.trunk(xs)  # (n_aug, d, h/2, w/2)
            return mean_probs(self.model, trunk, reps, keep, flips, tuple(x.shape[-2:]))[0]

    def __call__(self, rgb: np.ndarray, depth: np.ndarray | None = None):
        if rgb.ndim != 3 or rgb.shape[-1] != 3:
            raise ValueError(f"rgb must be (H, W, 3), got shape {rgb.shape}")
        d = None if depth is None else torch.as_tensor(depth)[None]
        x = frames_to_input(torch.as_tensor(rgb)[None], d, self.model.cfg.in_channels)
        probs = self.probabilities(x)
        return first_argmax(probs).numpy(), normalised_entropy(probs).numpy(), probs.numpy()
