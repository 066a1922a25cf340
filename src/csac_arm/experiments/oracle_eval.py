"""Roll the scripted oracle out on a task and summarise the paper's metrics."""

from __future__ import annotations

from pathlib import Path

from tqdm import tqdm

from ..envs import make_env
from ..envs.objects import load_custom_object
from ..envs.oracle import ScriptedOracle
from ..rl.rollout import evaluate
from .tables import PERCENT
from .video import VideoRecorder

COLUMNS = (("task", "task", ""), ("episodes", "episodes", ""), ("success", "success_rate", PERCENT),
           ("steps to success", "steps_to_success", ".1f"), ("energy", "energy", ".2f"), ("cost", "cost", ".3f"),
           ("work (J)", "work", ".1f"))
"""The table `csac-arm oracle` prints, one row per task."""


def evaluate_oracle(task: str, episodes: int = 20, split: str = "test", seed: int = 0,
                    control_mode: str = "joint_delta", video: str | Path | None = None,
                    video_episodes: int = 2, progress: bool = True, objects: tuple[str, ...] = ()) -> dict:
    """Run ``episodes`` oracle episodes (seeds seed, seed+1, ...); return metrics and per-episode rows.

    Metrics (paper Section 5, ``common.episodes.summarise``): success rate, mean steps to
    success (successful episodes), mean total energy per episode (sum over steps of the mean
    ||qdot||^2, no beta), plus mean constraint cost (with beta) and mean mechanical work (J).
    """
    custom = [load_custom_object(p) for p in objects] or None  # custom object files replace the split's
    env = make_env(task, split=split, control_mode=control_mode, render_mode="rgb_array" if video else None,
                   objects=custom)
    recorder = VideoRecorder(env, video_episodes) if video else None
    bar = lambda r: tqdm(r, desc=f"oracle {task}", disable=not progress, unit="ep")  # noqa: E731
    try:
        res = evaluate(ScriptedOracle(), env, episodes, seed=seed, per_episode=True, on_step=recorder, progress=bar)
    finally:
        env.close()
    if recorder is not None:
        recorder.write(video)
    rows = res.pop("episodes")
    return dict(task=task, split=split, control_mode=control_mode, episodes=episodes, objects=list(objects), **res,
                video=str(video) if video else None, rows=rows)
