"""Perception per frame, an older checkout of the package against this one, in one process.

What it measures
    The stages of ``perception_latency.py`` (K-pass segmentation with uncertainty, lifting
    to the world and tool frames, FCUW sampling, PointNet) with the package at
    ``--old-src`` (e.g. a ``git worktree`` of the parent commit) and with this checkout's,
    frame by frame in turn on the same hand-camera frames: on a noisy machine the ratio of
    the two is the evidence, not their absolute times. Both read the shipped segmenter
    and the same seeds; it also reports whether their labels, uncertainty and samples
    agree.
How to run
    git worktree add /tmp/wt_old HEAD~1
    .venv/bin/python benchmarks/perception_before_after.py --old-src /tmp/wt_old/src [--frames 80] [--threads 2] \
        [--backend onnx|torch] [--json out.json]
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # before NumPy: see csac_arm/__init__.py

import argparse  # noqa: E402
import importlib  # noqa: E402
import platform  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402


def load_pipeline(src: str | None, backend: str = "onnx") -> dict:
    """The perception pieces of the package at ``src`` (None: this checkout's), imported afresh."""
    for m in [m for m in sys.modules if m == "csac_arm" or m.startswith("csac_arm.")]:
        del sys.modules[m]
    if src:
        sys.path.insert(0, src)
    try:
        mods = {n: importlib.import_module(f"csac_arm.perception.{n}")
                for n in ("lifting", "loading", "pointnet", "sampling", "uncertainty")}
    finally:
        if src:
            sys.path.remove(src)
    lifting = mods["lifting"]
    if hasattr(lifting, "FrameLifter"):
        def make_lift(k):
            return lifting.FrameLifter(k, 144, 256)
    else:  # before the fused lifter: lift, then the two frame changes
        def make_lift(k):
            rays = lifting.pixel_rays(k, 144, 256)

            def lift(depth, cam_pos, cam_rot, tcp_pos, tcp_rot):
                world = lifting.to_world(lifting.lift(depth, None, rays), cam_pos, cam_rot)
                return world, lifting.from_world(world, tcp_pos, tcp_rot)
            return lift
    return dict(segmenter=mods["uncertainty"].UncertainSegmenter(mods["loading"].load_segmenter(), k=10,
                                                                     backend=backend),
                sampler=mods["sampling"].PartPointSampler(seed=0), net=mods["pointnet"].PointNet(9).eval(),
                make_lift=make_lift)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--old-src", required=True, help="the older package's parent folder (a checkout's src/)")
    ap.add_argument("--frames", type=int, default=80)
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--backend", choices=("onnx", "torch"), default="onnx", help="the segmenter's, in both")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from perception_latency import STAGES, collect_frames, time_frame

    frames = collect_frames(args.frames)
    torch.manual_seed(0)
    pipes = {"old": load_pipeline(args.old_src, args.backend)}
    torch.manual_seed(0)  # the same PointNet weights in both
    pipes["new"] = load_pipeline(None, args.backend)
    lifts = {v: p["make_lift"](frames[0]["k"]) for v, p in pipes.items()}
    times = {v: {s: [] for s in STAGES} for v in pipes}
    same = dict(labels=True, uncertainty_max_diff=0.0, samples_max_diff=0.0)
    for i, f in enumerate(frames):
        out = {}
        for v, p in pipes.items():
            dts, out[v] = time_frame(p["segmenter"], lifts[v], p["sampler"], p["net"], f)
            if i >= 10:
                for s, dt in zip(STAGES, dts):
                    times[v][s].append(1000 * dt)
        same["labels"] &= bool(np.array_equal(out["old"][0], out["new"][0]))
        same["uncertainty_max_diff"] = max(same["uncertainty_max_diff"], float(np.abs(out["old"][1] - out["new"][1]).max()))
        same["samples_max_diff"] = max(same["samples_max_diff"], float(np.abs(out["old"][2] - out["new"][2]).max()))
    med = {v: {s: statistics.median(x) for s, x in t.items()} for v, t in times.items()}
    print(f"median ms over {len(frames) - 10} frames, torch threads {args.threads}, segmenter backend {args.backend}; "
          f"old = {args.old_src}")
    print("| stage | old | new | new / old |\n|---|---|---|---|")
    for s in STAGES:
        print(f"| {s} | {med['old'][s]:.2f} | {med['new'][s]:.2f} | {med['new'][s] / med['old'][s]:.2f} |")
    print("outputs:", same)
    if args.json:
        from csac_arm.common.io import atomic_write_json

        atomic_write_json(args.json, dict(machine=f"{platform.processor() or platform.machine()}", threads=args.threads,
                                          backend=args.backend, old_src=args.old_src, frames=len(frames), median_ms=med,
                                          outputs=same))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
