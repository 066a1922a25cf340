"""A run's files on disk: the resolved config with its git commit (``config.json``), the
trainer checkpoint (``checkpoint.pt``, written atomically), and loading an agent back from
a checkpoint or a shipped policy file without building an env.

A checkpoint (and a shipped policy) records the network dimensions under ``dims``:
obs_dim (the flat vector), act_dim and points_shape (None for flat observations). Files
from before that are read by the shapes of their weights.
"""

from __future__ import annotations

import functools
import io
import json
import subprocess
from dataclasses import asdict
from pathlib import Path

import torch

from ..common.io import atomic_write_bytes, atomic_write_json
from .agent import Agent
from .config import TrainConfig, train_config_from_dict


@functools.cache
def git_commit() -> str:
    """The commit of the code that runs (for provenance), with '+dirty' when the package's
    tracked files differ from it; 'unknown' outside a git checkout. Read once per process
    (a run's start), so that a commit made while it runs is not claimed for its files."""
    pkg = Path(__file__).resolve().parents[1]
    try:
        head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=pkg).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."],
                                 capture_output=True, text=True, check=True, cwd=pkg).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"
    return head + ("+dirty" if changed else "")


NOT_BINDING = ("compile", "snapshot_every")  # speed and kept files, not results: a run resumes under other values


def write_run_config(out: Path, cfg: TrainConfig) -> None:
    """Write ``out/config.json`` (the resolved config and the git commit); a folder that
    holds a run with another config is an error that names the fields (use another
    folder). The saved config is read as its run had it (fields it predates at the values
    that run had), so that e.g. a version-1 observation run is not resumed at version 2.
    A resumed run keeps its first commit and lists the later ones in ``resumed_commits``."""
    path = Path(out) / "config.json"
    record = dict(config=asdict(cfg), git_commit=git_commit())
    if path.exists():
        old = json.loads(path.read_text())
        theirs = _jsonable(asdict(train_config_from_dict(old["config"], saved=True)))
        mine = _jsonable(asdict(cfg))
        diff = _differences(theirs, mine)
        if diff:
            raise ValueError(f"{out} holds a run with another config (saved, this run): {diff}; "
                             "use another --out")
        commits = old.get("resumed_commits", [])
        if git_commit() not in (old.get("git_commit"), *commits):
            commits = commits + [git_commit()]
        record = dict(config=asdict(cfg), git_commit=old.get("git_commit", "unknown"),
                      **({"resumed_commits": commits} if commits else {}),
                      **{k: old[k] for k in ("extended_from", "forked_from") if k in old})  # rl/extend.py
    atomic_write_json(path, record)


def _jsonable(d: dict) -> dict:
    return json.loads(json.dumps(d))


def _differences(saved: dict, cfg: dict, prefix: str = "") -> dict:
    """{field: (saved, this run)} of the fields that differ, those of NOT_BINDING aside."""
    out = {}
    for k in set(saved) | set(cfg):
        if k in NOT_BINDING:
            continue
        a, b = saved.get(k), cfg.get(k)
        if isinstance(a, dict) and isinstance(b, dict):
            out.update(_differences(a, b, f"{prefix}{k}."))
        elif a != b:
            out[f"{prefix}{k}"] = (a, b)
    return out


def save_checkpoint(path: Path, state: dict) -> None:
    buf = io.BytesIO()
    torch.save(state, buf)
    atomic_write_bytes(path, buf.getvalue())


def save_policy(path: Path, cfg, agent: Agent, provenance: dict) -> None:
    """A small deployable file: the run's config, the actor (and encoder) weights and their
    provenance; no critics, no optimisers, no replay. ``load_agent`` reads it."""
    save_checkpoint(Path(path), dict(config=asdict(cfg), dims=agent_dims(agent),
                                     agent=dict(actor=agent.actor.state_dict(),
                                                encoder=agent.encoder.state_dict() if agent.encoder is not None else None),
                                     provenance=provenance))


def load_checkpoint(path: str | Path, device: str = "cpu") -> dict:
    """The state saved at ``path`` (a file, or a run folder holding checkpoint.pt); a
    missing or corrupt file is an error that names it."""
    path = Path(path)
    if path.is_dir():
        path = path / "checkpoint.pt"
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint {path} not found")
    try:
        state = torch.load(path, map_location=device, weights_only=False)
        if not isinstance(state, dict) or "config" not in state or "agent" not in state:
            raise ValueError("no 'config' and 'agent' entries")
    except Exception as err:
        raise ValueError(f"checkpoint {path} is corrupt or not a csac-arm checkpoint ({err}); "
                         f"delete it to start over") from err
    return state


def teacher_provenance(path: str | Path) -> dict:
    """Where a policy file used as a teacher came from (its run, commit, step, evaluations)."""
    prov = torch.load(path, map_location="cpu", weights_only=False).get("provenance", {})
    return {k: v for k, v in prov.items() if k in ("run", "git_commit", "step", "note", "validation", "final_eval")}


def agent_dims(agent: Agent) -> dict:
    return dict(obs_dim=agent.obs_dim, act_dim=agent.act_dim,
                points_shape=list(agent.points_shape) if agent.points_shape else None)


def _dims_from_weights(agent_state: dict) -> dict:
    """Dimensions of an agent from its actor (and encoder) weights (files without ``dims``)."""
    actor = agent_state["actor"]
    feat, act_dim = actor["body.0.weight"].shape[1], actor["mean.weight"].shape[0]
    enc = agent_state.get("encoder")
    if enc is None:
        return dict(obs_dim=int(feat), act_dim=int(act_dim), points_shape=None)
    in_dim, feature_dim = enc["shared.0.weight"].shape[1], enc["head.2.weight"].shape[0]
    return dict(obs_dim=int(feat - feature_dim), act_dim=int(act_dim), points_shape=[-1, int(in_dim)])


def load_agent(checkpoint: str | Path, device: str = "cpu") -> tuple[TrainConfig, Agent]:
    """(TrainConfig, Agent) of a trainer checkpoint (or its run folder) or a shipped policy
    file (actor and encoder only)."""
    return agent_from_state(load_checkpoint(checkpoint, device), checkpoint)


def agent_from_state(state: dict, name: str | Path = "the policy") -> tuple[TrainConfig, Agent]:
    """(TrainConfig, Agent) of a loaded checkpoint or policy dict (``name`` for errors)."""
    try:
        cfg = train_config_from_dict(state["config"], saved=True)
        dims = state.get("dims") or _dims_from_weights(state["agent"])
        pts = tuple(dims["points_shape"]) if dims["points_shape"] else None
        agent = Agent(dims["obs_dim"], dims["act_dim"], cfg.agent, pts, total_steps=cfg.steps)
        agent_state = state["agent"]
        if "critic" in agent_state:
            agent.load_state_dict(agent_state)
        else:  # a shipped policy: actor (and encoder) only
            agent.actor.load_state_dict(agent_state["actor"])
            if agent.encoder is not None:
                agent.encoder.load_state_dict(agent_state["encoder"])
    except (KeyError, RuntimeError, TypeError) as err:
        raise ValueError(f"checkpoint {name} does not fit this version's networks ({err})") from err
    return cfg, agent
