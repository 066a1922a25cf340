"""`csac-arm demo`, the README's main job: the shipped CSAC policies and the scripted oracle
on held-out objects of all three tasks, side by side, and the camera policies (part point
clouds from the hand camera, ``<task>-points.pt``) where they ship.

Writes into the output folder: a video per policy (its first episodes: third-person view
beside the hand camera, a camera policy's sampled part points drawn on it),
demo_metrics.json, demo_table.md and demo_metrics.png.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..common.io import atomic_write_bytes, atomic_write_json
from ..envs import TASK_NAMES
from ..rl.env_factory import make_env_for
from ..rl.export import POLICIES_DIR
from ..rl.policy_file import load_policy
from ..rl.rollout import evaluate
from .oracle_eval import evaluate_oracle
from .tables import PERCENT, format_table
from .video import VideoRecorder

COLUMNS = (("task", "task", ""), ("policy", "who", ""), ("episodes", "episodes", ""),
           ("success", "success_rate", PERCENT), ("steps to success", "steps_to_success", ".1f"),
           ("energy", "energy", ".1f"), ("cost", "cost", ".2f"), ("work (J)", "work", ".1f"))


def rollout_policy(policy_file: Path, episodes: int, seed: int, video: Path | None, video_episodes: int = 2,
                   objects: tuple[str, ...] = ()) -> dict:
    """The shipped policy's metrics on ``episodes`` held-out episodes (or on the custom
    ``objects``), and its video."""
    cfg, policy = load_policy(policy_file)
    if cfg.obs.endswith("-frozen"):
        raise ValueError(f"{policy_file}: the demo runs state or point-cloud policies; this one uses {cfg.obs!r}")
    env = make_env_for(cfg, "test", render_mode="rgb_array" if video else None, objects=objects)
    recorder = VideoRecorder(env, video_episodes) if video else None
    res = evaluate(policy, env, episodes, seed=seed, per_episode=True, on_step=recorder)
    env.close()
    if recorder is not None:
        recorder.write(video)
    rows = res.pop("episodes")
    who = "CSAC policy" if cfg.obs == "state" else f"camera policy ({cfg.obs})"
    return dict(res, task=cfg.task, who=who, episodes=episodes, rows=rows,
                video=str(video) if video else None)


def run_demo(out: str | Path = "out/demo", episodes: int = 5, seed: int = 0, policies: str | Path = POLICIES_DIR,
             progress: bool = True, tasks: tuple[str, ...] = TASK_NAMES, objects: tuple[str, ...] = ()) -> dict:
    """The shipped policies beside the oracle on held-out objects of ``tasks``; with
    ``objects`` (custom object files, one task), on those objects instead."""
    if objects and len(tasks) != 1:
        raise ValueError(f"custom objects belong to one task: give one task with them, got {list(tasks)}")
    out, policies = Path(out), Path(policies)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    results = []
    for task in tasks:
        pol = policies / f"{task}.pt"
        if pol.exists():
            results.append(rollout_policy(pol, episodes, seed, out / f"{task}.mp4", objects=objects))
        cam = policies / f"{task}-points.pt"  # the camera policy (part point clouds), where one ships
        if cam.exists():
            results.append(rollout_policy(cam, episodes, seed, out / f"{task}-points.mp4", objects=objects))
        orc = evaluate_oracle(task, episodes=episodes, split="test", seed=seed, progress=progress,
                              video=None if pol.exists() else out / f"{task}.mp4", objects=objects)
        results.append(dict(orc, who="scripted oracle"))
    table = format_table(results, COLUMNS)
    atomic_write_json(out / "demo_metrics.json", results)
    atomic_write_bytes(out / "demo_table.md", (table + "\n").encode())
    _figure(results, out / "demo_metrics.png")
    return dict(out=str(out), table=table, results=results, seconds=time.perf_counter() - t0)


def _figure(results: list[dict], path: Path) -> None:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    who = sorted({r["who"] for r in results})
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for ax, (key, label) in zip(axes, (("success_rate", "success rate"), ("steps_to_success", "steps to success"),
                                       ("energy", "total energy per episode"))):
        for j, w in enumerate(who):
            vals = [next((r[key] for r in results if r["task"] == t and r["who"] == w), np.nan) for t in TASK_NAMES]
            width = 0.8 / len(who)
            ax.bar(np.arange(len(TASK_NAMES)) + width * (j + 0.5) - 0.4, vals, width=width, label=w)
        ax.set_xticks(range(len(TASK_NAMES)), TASK_NAMES)
        ax.set_title(label)
    axes[0].legend(fontsize=8, loc="lower left")
    fig.suptitle("Held-out objects: shipped policy vs scripted oracle")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
