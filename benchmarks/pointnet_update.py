"""Time of one PointNet update (issue 11): forward + backward + Adam of the paper's encoder
(9 -> 64 -> 128 -> 256 shared MLP with layer norm, masked max pool, 256 -> 128) on a batch
of clouds, in float32, beside the float32 update as it was before 2026-12-24 (the last
ReLU on every point, then amax: ``AmaxPointNet`` below), and on a CPU with native bfloat16
(AMX / AVX-512 BF16) under bfloat16 autocast, eager and compiled (torch.compile, inductor).
The variants alternate in rounds so that machine noise hits all alike; medians per update
are reported.

    .venv/bin/python benchmarks/pointnet_update.py [--batch 256] [--points 160] [--rounds 5] [--threads 2]
"""

from __future__ import annotations

import argparse
import platform
import statistics
import time

import torch

from csac_arm.common.io import atomic_write_json
from csac_arm.common.precision import cpu_has_bf16
from csac_arm.perception.pointnet import PointNet


class AmaxPointNet(PointNet):
    """The encoder's pass before 2026-12-24: the last ReLU on every point, then amax (the same
    values and weight gradients as now, a slower backward)."""

    def forward(self, points, mask=None):
        return self.pool(self.point_features(points), points, mask)

    def pool(self, h, points, mask=None):
        if mask is None:
            return self.head(h.amax(dim=1))
        h = h.masked_fill(~mask.bool().unsqueeze(-1), float("-inf"))
        return self.head(torch.nan_to_num(h.amax(dim=1), neginf=0.0))


def make(batch: int, points: int, precision: str, compiled: bool, amax: bool = False):
    torch.manual_seed(0)
    net = (AmaxPointNet if amax else PointNet)(9)
    opt = torch.optim.Adam(net.parameters(), lr=3e-4, foreach=True)
    fwd = torch.compile(net.forward) if compiled else net.forward
    x = torch.randn(batch, points, 9)
    mask = torch.rand(batch, points) > 0.1
    target = torch.randn(batch, net.feature_dim)

    def step():
        with torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
            loss = ((fwd(x, mask).float() - target) ** 2).mean()
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    return step


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--batch", type=int, default=256)
    p.add_argument("--points", type=int, default=160)
    p.add_argument("--updates", type=int, default=20)
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--threads", type=int, default=2)
    p.add_argument("--json", default=None)
    args = p.parse_args()
    torch.set_num_threads(args.threads)
    variants = {"fp32 eager": ("fp32", False), "fp32 eager, amax pool (before)": ("fp32", False, True)}
    if cpu_has_bf16():  # without native bf16 (AVX2 only) autocast is several times slower: not timed
        variants.update({"bf16 eager": ("bf16", False), "bf16 compiled": ("bf16", True)})
    steps = {k: make(args.batch, args.points, *v) for k, v in variants.items()}
    for f in steps.values():  # warm-up (and compile)
        for _ in range(3):
            f()
    times = {k: [] for k in steps}
    for _ in range(args.rounds):
        for k, f in steps.items():
            t0 = time.perf_counter()
            for _ in range(args.updates):
                f()
            times[k].append((time.perf_counter() - t0) / args.updates * 1e3)
    med = {k: statistics.median(v) for k, v in times.items()}
    base = med["fp32 eager"]
    print(f"PointNet update, {args.batch} clouds x {args.points} points, {args.threads} threads "
          f"({platform.processor() or platform.machine()}):")
    for k, v in med.items():
        print(f"  {k:30s} {v:7.2f} ms  ({base / v:.2f}x faster than fp32 eager)")
    if args.json:
        atomic_write_json(args.json, dict(vars(args), ms=med))


if __name__ == "__main__":
    main()
