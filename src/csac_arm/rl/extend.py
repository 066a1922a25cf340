"""Continue a training run to more env steps, in a new folder (issue 10's longer runs).

The trainer resumes a folder only under the config it was started with
(``checkpoint.write_run_config``, ``Agent.load_state_dict``), so a longer run is a deliberate
change of two fields, made here and nowhere else: ``steps``, and, for a budget schedule given
in fractions of the run (``budget_in_fractions``), its starts rescaled to the new length so
that theta changes at the same env steps as before (unscaled, theta would loosen again after
the old end). The run's files are copied (checkpoint.pt, best.pt, progress.csv, tb/), not its
evaluations (eval.json, val.json, best_val.json, best_eval.json: they belong to the old length),
and both saved configs are rewritten; then the same trainer call with the returned config
resumes the new folder where the old run stopped.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

from ..common.io import atomic_write_json
from .checkpoint import save_checkpoint

COPIED = ("checkpoint.pt", "best.pt", "progress.csv", "tb")


def extended_budget(budget, old_steps: int, new_steps: int) -> list[list[float]]:
    """A fractional schedule's (start, theta) pairs for ``new_steps`` with the same starts in env steps."""
    return [[float(s) * old_steps / new_steps, float(t)] for s, t in budget]


def _extend(config: dict, steps: int) -> dict:
    old = int(config["steps"])
    if steps <= old:
        raise ValueError(f"extend_run: --steps {steps} must exceed the run's {old}")
    agent = dict(config["agent"])
    if agent.get("budget_in_fractions") and agent.get("budget") is not None:
        agent["budget"] = extended_budget(agent["budget"], old, steps)
    return {**config, "steps": steps, "agent": agent}


def extend_run(run: str | Path, out: str | Path, steps: int) -> dict:
    """Copy ``run`` to ``out`` as a run of ``steps`` env steps; returns its config (a dict)."""
    run, out = Path(run), Path(out)
    if not (run / "checkpoint.pt").is_file() or not (run / "config.json").is_file():
        raise FileNotFoundError(f"extend_run: {run} holds no checkpoint.pt and config.json to continue")
    if out.exists():
        raise FileExistsError(f"extend_run: {out} exists; give a new folder")
    saved = json.loads((run / "config.json").read_text())
    config = _extend(saved["config"], steps)
    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    out.mkdir(parents=True)
    for name in COPIED:
        src = run / name
        if src.is_dir():
            shutil.copytree(src, out / name)
        elif src.is_file() and name != "checkpoint.pt":
            shutil.copy2(src, out / name)
    state["config"] = config
    state["agent"]["config"] = {**state["agent"]["config"], "budget": config["agent"]["budget"]}
    save_checkpoint(out / "checkpoint.pt", state)
    atomic_write_json(out / "config.json", {**saved, "config": config, "extended_from": dict(
        run=str(run), steps=int(saved["config"]["steps"]), at_step=int(state["step"]))})
    return config
