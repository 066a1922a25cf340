"""``csac-arm perception ...``: segmentation data, the segmenter's training, shipping and
evaluation, and the frozen PointNet's pretraining."""

from __future__ import annotations

import argparse
from pathlib import Path


def cmd_make_data(args) -> int:
    from ..perception.data import make_data

    if args.val < 0 or args.train < 0 or args.val + args.train == 0:
        raise SystemExit("csac-arm perception make-data: need --train and --val >= 0, not both 0")
    for split, n in (("val", args.val), ("train", args.train)):
        if n == 0:  # e.g. only held-out frames, to evaluate the shipped segmenter
            continue
        paths = make_data(args.out, split, n, shard_size=args.shard_size, seed=args.seed)
        print(f"{split}: {len(paths)} shards in {Path(args.out) / split}")
    return 0


def cmd_train_seg(args) -> int:
    from ..perception.segmenter import SegmenterConfig
    from ..perception.train_seg import SegTrainConfig, train_segmenter

    seg = SegmenterConfig(width=args.width, in_channels=4 if args.rgbd else 3, decoder_channels=args.decoder_channels,
                          input_scale=args.input_scale)
    res = train_segmenter(args.data, args.out, seg, SegTrainConfig(epochs=args.epochs, batch_size=args.batch_size,
                                                                   lr=args.lr, seed=args.seed))
    last = res["history"][-1] if res["history"] else {}
    print(f"checkpoint {res['checkpoint']}: {len(res['history'])} epochs, last loss {last.get('loss', float('nan')):.4f}")
    return 0


def cmd_ship_seg(args) -> int:
    from ..perception.train_seg import ship_segmenter

    res = ship_segmenter(args.checkpoint, args.out)
    print(f"{args.out}: epoch {res['epoch']}, {res['bytes'] / 1e3:.0f} KB, {res['segmenter_config']}")
    return 0


def cmd_eval_seg(args) -> int:
    from ..envs.objects import PART_CLASSES
    from ..perception.loading import DEFAULT_WEIGHTS
    from ..perception.train_seg import evaluate_segmenter

    res = evaluate_segmenter(args.weights or DEFAULT_WEIGHTS, args.data, args.out, precision=args.precision)
    print(f"held-out frames: {res['frames']}")
    print("| metric | overall (micro) | " + " | ".join(PART_CLASSES) + " |")
    print("|---|---|" + "---|" * len(PART_CLASSES))
    for key, overall in (("iou", res["micro_iou"]), ("f1", res["micro_f1"])):
        per = " | ".join(f"{res['per_class'][c][key]:.3f}" for c in PART_CLASSES)
        print(f"| {'mIoU' if key == 'iou' else 'mF1'} | {overall:.3f} | {per} |")
    print(f"wrote {args.out}/seg_metrics.json, seg_confusion.png, seg_predictions.png")
    return 0


def cmd_pretrain(args) -> int:
    from ..perception.loading import DEFAULT_ENCODER
    from ..perception.pretrain import PretrainConfig, pretrain_encoder

    args.out = args.out or str(DEFAULT_ENCODER)
    res = pretrain_encoder(args.out, PretrainConfig(episodes=args.episodes, epochs=args.epochs, seed=args.seed))
    print(f"encoder {args.out}: {res['train_frames']} training frames, {res['test_frames']} held-out frames")
    for split in ("train", "test"):
        e = res[f"{split}_error"]
        print(f"  {split:5s} median error: grasp point {100 * e['grasp_m']:.1f} cm, joint anchor "
              f"{100 * e['anchor_m']:.1f} cm, joint axis {e['axis_deg']:.1f} deg, progress {e['progress']:.3f}")
    return 0



def add_perception_commands(sub: argparse._SubParsersAction) -> None:
    """Register ``perception`` and its subcommands on the top-level subparsers ``sub``."""
    perception = sub.add_parser("perception", help="segmentation data, training and evaluation")
    psub = perception.add_subparsers(dest="perception_command", required=True)
    p = psub.add_parser("make-data", help="render synthetic RGB-D frames with part masks (resumable shards)")
    p.add_argument("--out", default="data/seg")
    p.add_argument("--train", type=int, default=6000, help="training frames")
    p.add_argument("--val", type=int, default=600, help="held-out validation frames")
    p.add_argument("--shard-size", type=int, default=200)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_make_data)
    p = psub.add_parser("train-seg", help="train the segmenter on CPU (resumes from --out)")
    p.add_argument("--data", default="data/seg")
    p.add_argument("--out", default="runs/seg/segmenter.pt")
    p.add_argument("--epochs", type=int, default=20)
    p.add_argument("--batch-size", type=int, default=32)
    p.add_argument("--lr", type=float, default=3e-3)
    p.add_argument("--width", type=float, default=0.5, help="MobileNetV2 width multiplier")
    p.add_argument("--decoder-channels", type=int, default=32)
    p.add_argument("--rgbd", action="store_true", help="RGB-D input instead of RGB")
    p.add_argument("--input-scale", type=float, default=0.5, help="frame resize before the network (1: full "
                                                                  "resolution, 4x the compute; thin handles)")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_train_seg)
    p = psub.add_parser("ship-seg", help="a deployable segmenter file from a train-seg checkpoint (no optimiser); "
                                         "runs name it with TrainConfig.segmenter / distill --segmenter")
    p.add_argument("checkpoint")
    p.add_argument("--out", required=True, help="e.g. src/csac_arm/perception/weights/segmenter-rgbd.pt")
    p.set_defaults(func=cmd_ship_seg)
    p = psub.add_parser("eval-seg", help="per-class IoU/F1 (micro), confusion matrix and predictions on held-out frames")
    p.add_argument("--weights", default=None, help="checkpoint (default: the shipped weights)")
    p.add_argument("--data", default="data/seg")
    p.add_argument("--out", default="out/seg")
    p.add_argument("--precision", choices=("fp32", "bf16"), default="fp32", help="bf16: under bfloat16 autocast")
    p.set_defaults(func=cmd_eval_seg)
    p = psub.add_parser("pretrain", help="pretrain the frozen PointNet encoder on privileged-state regression")
    p.add_argument("--out", default=None, help="default: the shipped file in src/csac_arm/perception/weights/")
    p.add_argument("--episodes", type=int, default=40, help="noisy oracle episodes per task (training instances)")
    p.add_argument("--epochs", type=int, default=60)
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_pretrain)
