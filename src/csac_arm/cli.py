"""The ``csac-arm`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

from .envs import CONTROL_MODES, TASKS


def _add_common(p: argparse.ArgumentParser) -> None:
    p.add_argument("--split", default="test", choices=["train", "test", "sample"], help="object instances to use")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode k uses seed + k)")
    p.add_argument("--control-mode", default="joint_delta", choices=CONTROL_MODES)


def cmd_oracle(args) -> int:
    from .common.io import atomic_write_json
    from .experiments.oracle_eval import evaluate_oracle, format_table

    res = evaluate_oracle(args.task, episodes=args.episodes, split=args.split, seed=args.seed,
                          control_mode=args.control_mode, video=args.video, video_episodes=args.video_episodes)
    print(format_table([res]))
    if args.video:
        print(f"video: {args.video}")
    if args.json:
        atomic_write_json(args.json, res)
        print(f"metrics: {args.json}")
    return 0


def cmd_demo(args) -> int:
    from .common.io import atomic_write_json
    from .experiments.oracle_eval import evaluate_oracle, format_table

    out = Path(args.out)
    t0 = time.perf_counter()
    results = []
    for task in TASKS:
        results.append(evaluate_oracle(task, episodes=args.episodes, split="test", seed=args.seed,
                                       video=out / f"{task}.mp4", video_episodes=min(2, args.episodes)))
    table = format_table(results)
    print("\nScripted oracle on held-out objects (energy: sum over steps of mean ||qdot||^2, Eq. 35 without beta)")
    print(table)
    atomic_write_json(out / "demo_metrics.json", results)
    (out / "demo_table.md").write_text(table + "\n")
    print(f"\nwrote {out}/: " + ", ".join(f"{t}.mp4" for t in TASKS) + ", demo_metrics.json, demo_table.md"
          f"  ({time.perf_counter() - t0:.0f} s)")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="csac-arm", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("oracle", help="roll out the scripted oracle: success, steps, energy; optional video")
    p.add_argument("--task", required=True, choices=sorted(TASKS))
    p.add_argument("--episodes", type=int, default=20)
    p.add_argument("--video", default=None, help="write the first episodes as a video (hand camera beside a "
                                                 "third-person view), e.g. door.mp4")
    p.add_argument("--video-episodes", type=int, default=2, help="episodes to put in the video")
    p.add_argument("--json", default=None, help="write metrics and per-episode rows to this JSON file")
    _add_common(p)
    p.set_defaults(func=cmd_oracle)

    p = sub.add_parser("demo", help="the main job: oracle on held-out objects of all three tasks, videos and table")
    p.add_argument("--out", default="out/demo", help="output folder")
    p.add_argument("--episodes", type=int, default=5, help="episodes per task")
    p.add_argument("--seed", type=int, default=0)
    p.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f"csac-arm {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
