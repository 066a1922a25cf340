"""Continue a training run to more env steps, or fork it with a later budget, in a new folder
(issue 10's longer runs and budget variants).

The trainer resumes a folder only under the config it was started with
(``checkpoint.write_run_config``, ``Agent.load_state_dict``), so a longer run is a deliberate
change of two fields, made here and nowhere else: ``steps``, and, for a budget schedule given
in fractions of the run (``budget_in_fractions``), its starts rescaled to the new length so
that theta changes at the same env steps as before (unscaled, theta would loosen again after
the old end). The run's files are carried over (checkpoint.pt, best.pt, progress.csv, tb/), not its
evaluations (eval.json, val.json, best_val.json, best_eval.json: they belong to the old length),
and both saved configs are rewritten; then the same trainer call with the returned config
resumes the new folder where the old run stopped.

A fork (``fork_run``) starts the new folder from any checkpoint of the run, its last or a
snapshot (``snapshot_every``: ``checkpoint-<step>.pt``), and may also give another budget
schedule, which must give the run's theta at every step up to the checkpoint's: the fork is
the same run until there, so a variant of the run's later budget costs the steps after the
fork, not the whole run again.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import torch

from ..common.io import atomic_write_json
from .checkpoint import save_checkpoint
from .run_log import RunLog
from .schedule import BudgetSchedule


def extended_budget(budget, old_steps: int, new_steps: int) -> list[list[float]]:
    """A fractional schedule's (start, theta) pairs for ``new_steps`` with the same starts in env steps."""
    return [[float(s) * old_steps / new_steps, float(t)] for s, t in budget]


def _extend(config: dict, steps: int, caller: str = "extend_run") -> dict:
    old = int(config["steps"])
    if steps <= old:
        raise ValueError(f"{caller}: --steps {steps} must exceed the run's {old}")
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
    state = torch.load(run / "checkpoint.pt", map_location="cpu", weights_only=False)
    config = _extend(state["config"], steps)
    _write_run(run / "checkpoint.pt", out, state, config, "extended_from",
               dict(run=str(run), steps=int(state["config"]["steps"]), at_step=int(state["step"])))
    return config


def _write_run(checkpoint: Path, out: Path, state: dict, config: dict, key: str, origin: dict) -> None:
    """The new folder of extend_run and fork_run: best.pt as it was at ``checkpoint`` (a
    snapshot's own copy), tb/ (the resumed writer drops the events after the checkpoint),
    progress.csv from the checkpoint's rows, the checkpoint under ``config``, and config.json
    with ``key``: ``origin``."""
    run = checkpoint.parent
    out.mkdir(parents=True)
    best = run / ("best.pt" if checkpoint.name == "checkpoint.pt" else checkpoint.name.replace("checkpoint-", "best-"))
    if best.is_file():
        shutil.copy2(best, out / "best.pt")
    if (run / "tb").is_dir():
        shutil.copytree(run / "tb", out / "tb")
    RunLog(out, state["rows"]).write_csv()
    state["config"] = config
    state["agent"]["config"] = {**state["agent"]["config"], "budget": config["agent"]["budget"]}
    save_checkpoint(out / "checkpoint.pt", state)
    saved = json.loads((run / "config.json").read_text())
    atomic_write_json(out / "config.json", {**saved, "config": config, key: origin})


def _schedule(agent: dict, steps: int) -> BudgetSchedule | None:
    if agent.get("budget") is None:
        return None
    return BudgetSchedule(agent["budget"], fractions=bool(agent.get("budget_in_fractions")), total_steps=steps)


def check_same_budget_until(old: dict, new: dict, step: int) -> None:
    """Raise unless the two configs' budgets give the same theta at every env step <= ``step``
    (both piecewise constant: compared at every start of either up to there)."""
    a, b = _schedule(old["agent"], int(old["steps"])), _schedule(new["agent"], int(new["steps"]))
    if (a is None) != (b is None):
        raise ValueError("fork_run: one config has a budget schedule and the other none")
    if a is None:
        return
    for s in sorted({0.0, *a.starts, *b.starts}):
        if s <= step and a(int(s)) != b(int(s)):
            raise ValueError(f"fork_run: the new budget gives theta {b(int(s))} at step {int(s)}, the run's gave "
                             f"{a(int(s))}; a fork from step {step} may change the budget only after it")


def fork_run(checkpoint: str | Path, out: str | Path, *, steps: int | None = None,
             budget: list | None = None) -> dict:
    """A new run folder ``out`` that resumes from ``checkpoint`` (a run's checkpoint.pt or a
    snapshot checkpoint-<step>.pt), as a run of ``steps`` env steps and/or under ``budget``
    ([[start, theta], ...] in the run's units); returns its config (a dict)."""
    checkpoint, out = Path(checkpoint), Path(out)
    run = checkpoint.parent
    if not checkpoint.is_file() or not (run / "config.json").is_file():
        raise FileNotFoundError(f"fork_run: {checkpoint} is not a checkpoint beside its run's config.json")
    if out.exists():
        raise FileExistsError(f"fork_run: {out} exists; give a new folder")
    state = torch.load(checkpoint, map_location="cpu", weights_only=False)
    at = int(state["step"])
    old = state["config"]
    config = _extend(old, steps, "fork_run") if steps is not None and steps != int(old["steps"]) else dict(old)
    if budget is not None:
        config = {**config, "agent": {**config["agent"], "budget": [[float(s), float(t)] for s, t in budget]}}
        check_same_budget_until(old, config, at)
    if at >= int(config["steps"]):
        raise ValueError(f"fork_run: the checkpoint is at step {at}, the run would end at {config['steps']}")
    _write_run(checkpoint, out, state, config, "forked_from", dict(
        checkpoint=str(checkpoint), steps=int(old["steps"]), at_step=at, budget=old["agent"].get("budget")))
    return config
