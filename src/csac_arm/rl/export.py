"""Deployment: the deterministic policy as one ONNX graph plus its observation spec.

The graph maps the flat observation vector (the run's ObsAdapter layout: the observation
dict's keys sorted, each flattened) to the env action (tanh of the actor's mean, scaled to
the action box). Runs with point clouds take ``points`` (1, N, F) and ``mask`` (1, N) as
well: with a shared encoder (obs 'points', 'points-gt') the PointNet is in the graph; with a
frozen encoder ('-frozen' obs) the frozen PointNet is put in the graph too and computes the
'feature' entry of the vector, so that the deployed model takes points, not features.
A teacher acting on the camera's estimate of its task state (``rl.estimate``) exports as
one graph too: the estimator (PointNet inside), the estimate mapped to the world frame with
the tool pose from the vector, and the teacher's actor on the estimated task state.
The spec JSON beside the model lists the inputs, the vector's layout and the action box.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

from ..common.io import atomic_write_bytes, atomic_write_json
from ..perception.task_estimator import task_state_from_estimate_t
from .buffer import ObsAdapter
from .checkpoint import load_agent, save_policy
from .env_factory import make_env_for


def _layout(space, adapt: ObsAdapter) -> list[dict]:
    """Where each observation entry sits in the flat 'obs' input."""
    layout, offset = [], 0
    keys = adapt.keys or ["obs"]
    for k in keys:
        n = int(np.prod(space[k].shape)) if adapt.keys else adapt.dim
        layout.append(dict(key=k, offset=offset, size=n))
        offset += n
    return layout


def _write_spec(onnx_path: Path, cfg, method: str, env, names: list[str], inputs: list[torch.Tensor],
                layout: list[dict], note: str, checkpoint, **fields) -> dict:
    """``<onnx_path>.json``: what the graph takes (inputs, the 'obs' layout) and gives (the action box)."""
    if cfg.obs == "state" and cfg.obs_version >= 3:  # the graph cannot cast the rays itself
        note += ("; 'task' ends with the grasp depths (envs.scene.grasp_depths: ray casts along the grasp "
                 "site's approach axis at the episode's start), which a deployment must supply")
    spec = dict(task=cfg.task, method=method, **fields, obs=cfg.obs, obs_version=cfg.obs_version,
                control_mode=cfg.control_mode,
                inputs={n: list(x.shape[1:]) for n, x in zip(names, inputs)}, obs_layout=layout,
                note="'obs' is the observation dict's entries in this order, each flattened, float32" + note,
                action=dict(low=env.action_space.low.tolist(), high=env.action_space.high.tolist()),
                checkpoint=str(checkpoint))
    atomic_write_json(str(onnx_path) + ".json", spec)
    return spec


def _write_onnx(module: nn.Module, inputs: list[torch.Tensor], names: list[str], onnx_path: Path) -> None:
    onnx_path.parent.mkdir(parents=True, exist_ok=True)
    tmp = onnx_path.with_name(onnx_path.name + ".tmp")
    batch = torch.export.Dim("batch")
    with torch.no_grad():
        torch.onnx.export(module, tuple(inputs), str(tmp), input_names=names, output_names=["action"],
                          dynamic_shapes=tuple({0: batch} for _ in inputs), dynamo=True)
    atomic_write_bytes(onnx_path, tmp.read_bytes())
    tmp.unlink()


class DeployedEstimatedPolicy(nn.Module):
    """obs (B, D), points (B, N, F), mask (B, N) -> action (B, A): the teacher's actor on the
    task state that the estimator reads from the camera (``rl.estimate.EstimatedStatePolicy``)."""

    def __init__(self, policy, layout: list[dict], low: np.ndarray, high: np.ndarray):
        super().__init__()
        self.estimator, self.version = policy.estimator, policy.version
        self.teacher = DeployedPolicy(policy.teacher.actor, low, high)  # its actor on the estimated state vector
        where = {e["key"]: (e["offset"], e["offset"] + e["size"]) for e in layout}
        missing = [k for k in policy.teacher_adapt.keys if k != "task" and k not in where]
        if missing or "tcp_pose" not in where:
            raise ValueError(f"the camera observation lacks the teacher's entries {missing or ['tcp_pose']}")
        self.tcp = where["tcp_pose"]
        self.teacher_slots = [None if k == "task" else where[k] for k in policy.teacher_adapt.keys]

    def forward(self, obs: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        est = self.estimator.estimate(obs, points, mask)
        task = task_state_from_estimate_t(est, obs[:, self.tcp[0]:self.tcp[1]], self.version)
        vec = torch.cat([task if s is None else obs[:, s[0]:s[1]] for s in self.teacher_slots], dim=-1)
        return self.teacher(vec)


def _export_estimated(path: Path, onnx_path: Path) -> dict:
    from .estimate import load_estimated_policy

    cfg, policy = load_estimated_policy(path)
    env = make_env_for(cfg, "test")
    adapt = ObsAdapter(env.observation_space)
    layout = _layout(env.observation_space, adapt)
    module = DeployedEstimatedPolicy(policy, layout, env.action_space.low, env.action_space.high).eval()
    inputs = [torch.zeros(2, adapt.dim), torch.zeros(2, *adapt.points_shape),
              torch.ones(2, adapt.points_shape[0], dtype=torch.bool)]
    names = ["obs", "points", "mask"]
    _write_onnx(module, inputs, names, onnx_path)
    return _write_spec(onnx_path, cfg, policy.teacher.cfg.method, env, names, inputs, layout,
                       "; 'mask' is part_present repeated per part's points", path, policy_kind="estimated-state")


class DeployedPolicy(nn.Module):
    """obs (B, D) [, points (B, N, F), mask (B, N)] -> action (B, A) in the env's action box."""

    def __init__(self, actor: nn.Module, low: np.ndarray, high: np.ndarray, encoder: nn.Module | None = None,
                 feature_slot: tuple[int, int] | None = None, shared_encoder: bool = False):
        super().__init__()
        self.actor, self.encoder = actor, encoder
        self.feature_slot, self.shared = feature_slot, shared_encoder
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))

    def forward(self, obs: torch.Tensor, points: torch.Tensor | None = None,
                mask: torch.Tensor | None = None) -> torch.Tensor:
        if self.encoder is not None and self.shared:
            obs = torch.cat([self.encoder(points, mask), obs], dim=-1)
        elif self.encoder is not None:  # frozen encoder: its feature fills the vector's 'feature' slot
            a, b = self.feature_slot
            obs = torch.cat([obs[:, :a], self.encoder(points, mask), obs[:, a:]], dim=-1)
        h = self.actor.body(obs)
        act = torch.tanh(self.actor.mean(h))
        return self.low + (act + 1.0) * 0.5 * (self.high - self.low)


def export_onnx(checkpoint: str | Path, onnx_path: str | Path) -> dict:
    """Write ``onnx_path`` and ``<onnx_path>.json`` (the spec); returns the spec."""
    from .policy_file import policy_kind

    if policy_kind(checkpoint) != "agent":
        return _export_estimated(Path(checkpoint), Path(onnx_path))
    cfg, agent = load_agent(checkpoint)
    env = make_env_for(cfg, "test")
    space = env.observation_space
    adapt = ObsAdapter(space)
    layout = _layout(space, adapt)
    encoder, slot, shared = None, None, False
    if agent.encoder is not None:
        encoder, shared = agent.encoder, True
    elif cfg.obs.endswith("-frozen"):
        encoder = env.encoder
        f = next(e for e in layout if e["key"] == "feature")
        slot = (f["offset"], f["offset"] + f["size"])
    policy = DeployedPolicy(agent.actor, env.action_space.low, env.action_space.high, encoder, slot, shared).eval()

    obs_dim = adapt.dim - (slot[1] - slot[0] if slot else 0)
    inputs = [torch.zeros(2, obs_dim)]  # batch 2: a batch of 1 would be specialised by torch.export
    names = ["obs"]
    if encoder is not None:
        n_pts, n_feat = adapt.points_shape if shared else env.sampler.out_shape
        inputs += [torch.zeros(2, n_pts, n_feat), torch.ones(2, n_pts, dtype=torch.bool)]
        names += ["points", "mask"]
    _write_onnx(policy, inputs, names, Path(onnx_path))
    return _write_spec(Path(onnx_path), cfg, cfg.agent.method, env, names, inputs,
                       [e for e in layout if not (slot and e["key"] == "feature")],
                       "; the 'feature' entry is computed inside the graph from points and mask" if slot else "",
                       checkpoint)


POLICIES_DIR = Path(__file__).resolve().parent / "policies"
"""The shipped policies (`csac-arm demo` loads <task>.pt from here)."""


def ship_policy(checkpoint: str | Path, out: str | Path, note: str = "") -> dict:
    """A small deployable file: the run's config, the actor (and encoder) weights, and where
    they came from (the run, its git commit, its final evaluation if any); no critics, no
    optimisers, no replay."""
    from .policy_file import policy_kind

    checkpoint = Path(checkpoint)
    if policy_kind(checkpoint) != "agent":
        raise ValueError(f"{checkpoint} is a teacher acting on a camera estimate of its state; a shipped policy file "
                         f"by ship_policy is written only for an agent's actor (copy the file itself to deploy it)")
    run = checkpoint if checkpoint.is_dir() else checkpoint.parent
    cfg, agent = load_agent(checkpoint)
    meta = json.loads((run / "config.json").read_text()) if (run / "config.json").exists() else {}
    ev = run / ("best_eval.json" if checkpoint.name == "best.pt" else "eval.json")  # keep_best's own evaluation
    final = json.loads(ev.read_text()) if ev.exists() else None
    if final:
        final = {k: v for k, v in final.items() if k != "episodes"}
    own = torch.load(checkpoint, map_location="cpu", weights_only=False).get("provenance", {}) \
        if checkpoint.is_file() else {}  # a policy file (best.pt, distill's policy.pt) says its own commit
    provenance = dict(run=str(run), git_commit=meta.get("git_commit", own.get("git_commit", "unknown")),
                      final_eval=final, note=note, **({"source": own} if own else {}))
    save_policy(Path(out), cfg, agent, provenance)
    return provenance


def flat_obs(obs: dict | np.ndarray, spec: dict) -> np.ndarray:
    """The 'obs' input (1, D) of the exported graph from an env observation."""
    if not isinstance(obs, dict):
        return np.asarray(obs, np.float32).reshape(1, -1)
    return np.concatenate([np.asarray(obs[e["key"]], np.float32).reshape(-1) for e in spec["obs_layout"]])[None]


def load_spec(onnx_path: str | Path) -> dict:
    return json.loads(Path(str(onnx_path) + ".json").read_text())
