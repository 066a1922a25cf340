"""Perception-to-state latency per frame, by stage, and its scaling with K.

What it measures
    On real hand-camera frames (noisy scripted-oracle rollouts of the three tasks on
    held-out objects), the wall-clock time of each stage of the 'points' observation
    with the learned segmenter: K-pass segmentation with uncertainty (MC dropout + TTA,
    one batched forward, mean softmax, normalised entropy), lifting to the tool frame,
    frame-consistent uncertainty-aware sampling (N_s = 32 per part, k_fc = 40), and the
    PointNet feature. torch uses 2 threads. Medians over the frames (after a warm-up),
    then the total's median for several K. Several ``--backends`` (the segmenter's
    encoder and decoder in ONNX Runtime or eager PyTorch) are timed frame by frame in
    turn, so that their ratio is measured side by side.

How to run
    .venv/bin/python benchmarks/perception_latency.py [--frames 150] [--ks 1 2 5 10 20] [--backends onnx torch] [--json out.json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: see csac_arm/__init__.py

import argparse  # noqa: E402
import platform
import statistics
import sys
import time

import numpy as np
import torch

import csac_arm
from csac_arm.common.io import atomic_write_json
from csac_arm.envs.oracle import ScriptedOracle
from csac_arm.perception.lifting import FrameLifter
from csac_arm.perception.loading import load_segmenter
from csac_arm.perception.pointnet import PointNet
from csac_arm.perception.sampling import PartPointSampler
from csac_arm.perception.uncertainty import BACKENDS, UncertainSegmenter


def collect_frames(n: int, seed: int = 0) -> list[dict]:
    frames, rng = [], np.random.default_rng(seed)
    envs = [csac_arm.make_env(t, obs_mode="rgbd", split="test") for t in csac_arm.ENV_IDS]
    while len(frames) < n:
        env = envs[len(frames) % 3]
        obs, _ = env.reset(seed=int(rng.integers(1e6)))
        oracle = ScriptedOracle()
        oracle.reset(env)
        for _ in range(30):
            d, sc = env.data, env.scene
            frames.append(dict(rgb=obs["rgb"], depth=obs["depth"], cam=(d.cam_xpos[sc.hand_camera].copy(),
                               d.cam_xmat[sc.hand_camera].reshape(3, 3).copy()),
                               tcp=(d.site_xpos[sc.tcp_site].copy(), d.site_xmat[sc.tcp_site].reshape(3, 3).copy()),
                               k=env.camera_intrinsics()))
            obs, _, term, trunc, _ = env.step(np.clip(oracle.act(obs) + 0.2 * rng.normal(size=8), -1, 1))
            if term or trunc:
                break
    for env in envs:  # free the GL contexts (and their render threads) before timing
        env.close()
    return frames[:n]


STAGES = ("segment+uncertainty", "lift", "sample", "pointnet", "total")


def time_frame(segmenter, lift, sampler, net, f: dict, precision: str = "fp32"):
    """One frame through the four stages: ((seconds per stage, as STAGES), (labels, uncertainty,
    sampled points)). ``lift(depth, cam_pos, cam_rot, tcp_pos, tcp_rot)`` -> (world, tool)."""
    t0 = time.perf_counter()
    labels, unc, _ = segmenter(f["rgb"], f["depth"])
    t1 = time.perf_counter()
    world, tool = lift(f["depth"], *f["cam"], *f["tcp"])
    t2 = time.perf_counter()
    feats, present = sampler.sample(tool, labels, unc, consistency_points=world)
    t3 = time.perf_counter()
    with torch.inference_mode(), torch.autocast("cpu", dtype=torch.bfloat16, enabled=precision == "bf16"):
        net(torch.from_numpy(feats)[None], torch.from_numpy(np.repeat(present, 32))[None])
    t4 = time.perf_counter()
    return (t1 - t0, t2 - t1, t3 - t2, t4 - t3, t4 - t0), (labels, unc, feats)


def run(frames, k: int, backends=("onnx",), warmup: int = 10, precision: str = "fp32") -> dict[str, dict]:
    """Per backend, the per-stage times (ms) of each frame after the warm-up."""
    model = load_segmenter()
    segs = {b: UncertainSegmenter(model, k=k, n_aug=min(2, k), precision=precision, backend=b) for b in backends}
    segs = {seg.backend: seg for seg in segs.values()}  # bf16 runs on torch whatever was asked
    samplers = {b: PartPointSampler(seed=0) for b in segs}  # each its own frame-consistency queue
    net = PointNet(9).eval()
    lifter = FrameLifter(frames[0]["k"], 144, 256)
    times = {b: {s: [] for s in STAGES} for b in segs}
    for i, f in enumerate(frames):
        for b, seg in segs.items():  # in turn on each frame: a side-by-side ratio on a noisy machine
            dts, _ = time_frame(seg, lifter, samplers[b], net, f, precision)
            if i >= warmup:
                for s, dt in zip(STAGES, dts):
                    times[b][s].append(1000 * dt)
    return times


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--frames", type=int, default=150)
    ap.add_argument("--ks", type=int, nargs="+", default=[1, 2, 5, 10, 20])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--precision", choices=("fp32", "bf16"), default="fp32",
                    help="bf16: segmenter and PointNet under bfloat16 autocast")
    ap.add_argument("--backends", nargs="+", choices=BACKENDS, default=["onnx"],
                    help="segmenter backends, timed in turn on each frame (bf16 runs on torch)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    frames = collect_frames(args.frames)
    result = dict(machine=f"{platform.processor() or platform.machine()}, torch threads {args.threads}",
                  precision=args.precision, backends=args.backends, frames=len(frames), by_k={})
    main_k = 10 if 10 in args.ks else args.ks[0]
    for k in args.ks:
        t = run(frames, k, backends=args.backends, precision=args.precision)
        result["by_k"][k] = {b: {s: dict(median=statistics.median(v), p90=float(np.percentile(v, 90)))
                                 for s, v in tb.items()} for b, tb in t.items()}
    for b in result["by_k"][main_k]:
        print(f"perception latency per frame ({args.precision}, {b}), K = {main_k} "
              f"(median / p90 ms over {len(frames) - 10} frames)")
        for s, v in result["by_k"][main_k][b].items():
            print(f"  {s:20s} {v['median']:7.2f} / {v['p90']:7.2f}")
    print("\n| K | backend | total median (ms) | segment+uncertainty median (ms) |\n|---|---|---|---|")
    for k, v in result["by_k"].items():
        for b, vb in v.items():
            print(f"| {k} | {b} | {vb['total']['median']:.2f} | {vb['segment+uncertainty']['median']:.2f} |")
    if args.json:
        atomic_write_json(args.json, result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
