"""Roll the scripted oracle out on a task and summarise the paper's metrics."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm import tqdm

from ..envs import make_env
from ..envs.oracle import ScriptedOracle, run_oracle_episode
from ..common.io import write_video


def evaluate_oracle(task: str, episodes: int = 20, split: str = "test", seed: int = 0,
                    control_mode: str = "joint_delta", video: str | Path | None = None,
                    video_episodes: int = 2, progress: bool = True) -> dict:
    """Run ``episodes`` oracle episodes (seeds seed, seed+1, ...); return metrics and per-episode rows.

    Metrics (paper Section 5): success rate, mean steps to success (successful episodes),
    mean total energy per episode (sum over steps of the mean ||qdot||^2, no beta), plus
    mean constraint cost (with beta) and mean mechanical work (J).
    """
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    env = make_env(task, split=split, control_mode=control_mode,
                   render_mode="rgb_array" if video else None)
    oracle = ScriptedOracle()
    rows, frames = [], []
    try:
        for k in tqdm(range(episodes), desc=f"oracle {task}", disable=not progress, unit="ep"):
            record = frames if (video and k < video_episodes) else None
            rows.append(run_oracle_episode(env, seed=seed + k, oracle=oracle, frames=record))
    finally:
        env.close()
    if video:
        write_video(video, frames, fps=env.metadata["render_fps"])
    return dict(task=task, split=split, control_mode=control_mode, episodes=episodes, **summarise(rows),
                video=str(video) if video else None, rows=rows)


def summarise(rows: list[dict]) -> dict:
    ok = [r for r in rows if r["success"]]
    return dict(success_rate=float(np.mean([r["success"] for r in rows])),
                steps_to_success=float(np.mean([r["steps_to_success"] for r in ok])) if ok else float("nan"),
                energy=float(np.mean([r["energy"] for r in rows])),
                cost=float(np.mean([r["cost"] for r in rows])),
                power=float(np.mean([r["power"] for r in rows])),
                physics_errors=int(sum(r["physics_error"] is not None for r in rows)))


def format_table(results: list[dict]) -> str:
    """A Markdown table of oracle metrics, one row per task."""
    lines = ["| task | episodes | success | steps to success | energy | cost | work (J) |",
             "|---|---|---|---|---|---|---|"]
    for r in results:
        lines.append(f"| {r['task']} | {r['episodes']} | {100 * r['success_rate']:.0f} % | "
                     f"{r['steps_to_success']:.1f} | {r['energy']:.2f} | {r['cost']:.3f} | {r['power']:.1f} |")
    return "\n".join(lines)
