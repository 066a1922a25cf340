"""The teacher's task state estimated from the hand camera (issue 12, the state route).

A distilled student imitates the teacher's *actions*; this module estimates the teacher's
*input* instead: the object's target point, grasp frame, joint axis and anchor, joint
position, progress and goal (``ObservationMixin.task_state``), from the part point cloud and
proprioception, so that the state policy itself can act on the estimate. What the camera
must learn is then geometry, which does not depend on who drives the arm, rather than a
fast teacher's corrections off its own path.

Geometry is estimated in the tool frame (where the points are) and mapped to the world
with the tool's pose, which a robot knows from its joint encoders (``tcp_pose``, a
proprioceptive entry). Positions are predicted as an offset from the centroid of the
target part's sampled points (zero where none is in view): a max pool keeps which
features occur, not precisely where, and a grasp needs the handle to about a centimetre
(``results/distill/README.md``: the drawer teacher loses 10 points at a 1 cm bias).
With ``votes`` the target point is instead the weighted mean of votes cast by the target
part's points, each its own position plus an offset predicted from its local feature and the
global one (Hough voting, as VoteNet: Qi et al. 2019): a regression from the pooled feature
carried a bias of 4 cm on a foreign handle (``results/foreign/README.md``, "The target error is
a bias").
"""

from __future__ import annotations

import mujoco
import numpy as np
import torch
from torch import nn

from ..rl.networks import mlp
from .pointnet import PointNet

ESTIMATE_FIELDS = (("target", 3), ("grasp_x", 3), ("grasp_y", 3), ("axis", 3), ("anchor", 3), ("q", 1),
                   ("progress", 1), ("q_goal", 1))
"""What is estimated, in the tool frame: the target point, the first two columns of the
grasp frame's rotation, the joint axis, the joint anchor, then the joint position, the
progress and the goal position (18 numbers)."""
ESTIMATE_DIM = sum(n for _, n in ESTIMATE_FIELDS)
_OFFSET_FROM_CENTROID = (slice(0, 3), slice(12, 15))  # target and anchor: centroid + learned offset
VOTE_SCALE = 0.1
"""Metres per unit of a vote's predicted offset (a point of a bar is up to ~10 cm from its centre)."""
DEPTH_FIELDS = (("depths", 2),)
"""Observation version 3's addition: the grasp depths (``envs.scene.grasp_depths``), scalars
along the approach axis, so the same in every frame."""


def estimate_dim(obs_version: int) -> int:
    """The estimate's length for a teacher of ``obs_version``: 18, and 20 from version 3."""
    return ESTIMATE_DIM + (sum(n for _, n in DEPTH_FIELDS) if obs_version >= 3 else 0)


def check_estimate(est_dim: int, obs_version: int) -> None:
    """A clear error for an estimate that does not hold what a version-``obs_version`` teacher reads."""
    if est_dim != estimate_dim(obs_version):
        raise ValueError(f"an estimate of {est_dim} numbers does not give a version-{obs_version} task state, "
                         f"which needs {estimate_dim(obs_version)} (version 3 adds the grasp depths): use an "
                         f"estimator fitted for a teacher of that version")


def quat_to_mat(quat: np.ndarray) -> np.ndarray:
    """(4,) unit quaternion (w, x, y, z) -> (3, 3) rotation."""
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=np.float64))
    return mat.reshape(3, 3)


def true_estimate_target(base, obs_version: int = 2) -> np.ndarray:
    """The quantities the estimator learns, from the simulator (training labels only): 18
    numbers, and from ``obs_version`` 3 the grasp depths."""
    sc, d = base.scene, base.data
    t, rot = d.site_xpos[sc.tcp_site], d.site_xmat[sc.tcp_site].reshape(3, 3)
    grasp = d.site_xmat[sc.grasp_site].reshape(3, 3) if sc.grasp_site >= 0 else d.xmat[sc.moving_body].reshape(3, 3)
    g = rot.T @ grasp
    task = base.task_state(1)  # q, progress, q_goal at 13:16
    parts = [rot.T @ (base.target_point() - t), g[:, 0], g[:, 1], rot.T @ d.xaxis[sc.obj_joint],
             rot.T @ (d.xanchor[sc.obj_joint] - t), task[13:16]]
    if obs_version >= 3:
        parts.append(base.grasp_depths())
    return np.concatenate(parts).astype(np.float32)


def task_state_from_estimate(est: np.ndarray, tcp_pose: np.ndarray, obs_version: int = 2) -> np.ndarray:
    """An estimate (18 or 20,) in the tool frame and the tool's pose (7,: position, quaternion)
    -> the teacher's task state (16, 19 or 21,) in the world frame, as ``task_state`` lays it out."""
    check_estimate(len(est), obs_version)
    t, rot = np.asarray(tcp_pose[:3], np.float64), quat_to_mat(tcp_pose[3:7])
    est = np.asarray(est, np.float64)
    x = est[3:6] / max(np.linalg.norm(est[3:6]), 1e-8)  # Gram-Schmidt: the nearest rotation's frame
    y = est[6:9] - x * (x @ est[6:9])
    y /= max(np.linalg.norm(y), 1e-8)
    grasp = rot @ np.stack([x, y, np.cross(x, y)], axis=1)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, grasp.reshape(-1))
    quat = quat if quat[0] >= 0 else -quat  # one sign per rotation, as task_state
    axis = rot @ est[9:12]
    rel = rot @ est[0:3]
    parts = [t + rel, quat, axis / max(np.linalg.norm(axis), 1e-8), t + rot @ est[12:15], est[15:18]]
    if obs_version >= 2:
        parts.append(rel)
    if obs_version >= 3:
        parts.append(est[18:20])
    return np.concatenate(parts).astype(np.float32)


def _quat_to_mat_t(q: torch.Tensor) -> torch.Tensor:
    """(B, 4) quaternions (w, x, y, z) -> (B, 3, 3) rotations."""
    w, x, y, z = (q / q.norm(dim=-1, keepdim=True)).unbind(-1)
    rows = [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y),
            2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x),
            2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]
    return torch.stack(rows, -1).reshape(-1, 3, 3)


def _mat_to_quat_t(m: torch.Tensor) -> torch.Tensor:
    """(B, 3, 3) rotations -> (B, 4) unit quaternions with w >= 0. Branch-free (an exported
    graph has no data-dependent control flow): the four classic formulas, each exact where
    its pivot is large, and the one with the largest pivot taken."""
    m00, m01, m02 = m[:, 0, 0], m[:, 0, 1], m[:, 0, 2]
    m10, m11, m12 = m[:, 1, 0], m[:, 1, 1], m[:, 1, 2]
    m20, m21, m22 = m[:, 2, 0], m[:, 2, 1], m[:, 2, 2]
    piv = torch.stack([1 + m00 + m11 + m22, 1 + m00 - m11 - m22, 1 - m00 + m11 - m22, 1 - m00 - m11 + m22], -1)
    cand = torch.stack([
        torch.stack([piv[:, 0], m21 - m12, m02 - m20, m10 - m01], -1),
        torch.stack([m21 - m12, piv[:, 1], m01 + m10, m02 + m20], -1),
        torch.stack([m02 - m20, m01 + m10, piv[:, 2], m12 + m21], -1),
        torch.stack([m10 - m01, m02 + m20, m12 + m21, piv[:, 3]], -1)], 1)  # (B, 4 formulas, 4)
    pick = torch.nn.functional.one_hot(piv.argmax(-1), 4).to(m.dtype)
    q = torch.einsum("bk,bkj->bj", pick, cand)
    q = q / q.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    return torch.where(q[:, :1] < 0, -q, q)


def _unit_t(v: torch.Tensor) -> torch.Tensor:
    return v / v.norm(dim=-1, keepdim=True).clamp_min(1e-8)


def task_state_from_estimate_t(est: torch.Tensor, tcp_pose: torch.Tensor, obs_version: int = 2) -> torch.Tensor:
    """``task_state_from_estimate`` on batches of tensors (B, 18 or 20), (B, 7) -> (B, 16, 19
    or 21), in operations an ONNX graph holds (the deployed estimated-state policy's)."""
    check_estimate(est.shape[1], obs_version)
    t, rot = tcp_pose[:, :3], _quat_to_mat_t(tcp_pose[:, 3:7])
    apply = lambda v: torch.einsum("bij,bj->bi", rot, v)  # noqa: E731
    x = _unit_t(est[:, 3:6])
    y = est[:, 6:9]
    y = _unit_t(y - x * (x * y).sum(-1, keepdim=True))
    grasp = torch.einsum("bij,bjk->bik", rot, torch.stack([x, y, torch.cross(x, y, dim=-1)], -1))
    rel = apply(est[:, 0:3])
    parts = [t + rel, _mat_to_quat_t(grasp), _unit_t(apply(est[:, 9:12])), t + apply(est[:, 12:15]), est[:, 15:18]]
    if obs_version >= 2:
        parts.append(rel)
    if obs_version >= 3:
        parts.append(est[:, 18:20])
    return torch.cat(parts, -1)


def checked_near_clip(near_clip) -> tuple[float, float] | None:
    """``near_clip`` as (distance, radius) floats in metres, or None; anything else is an error."""
    if near_clip is None:
        return None
    if not (len(near_clip) == 2 and near_clip[0] > 0 and near_clip[1] >= 0):
        raise ValueError(f"near_clip must be (distance > 0, radius >= 0) in metres, got {near_clip}")
    return float(near_clip[0]), float(near_clip[1])


def shortened_offset(target: torch.Tensor, centroid: torch.Tensor, radius: float) -> torch.Tensor:
    """``target`` (B, 3) moved towards ``centroid`` (B, 3) along their offset until it is at most
    ``radius`` long (``TaskStateEstimator.near_clip``'s correction)."""
    off = target - centroid
    return centroid + off * (radius / off.norm(dim=1, keepdim=True).clamp_min(max(radius, 1e-12)))


class TaskStateEstimator(nn.Module):
    """(flat proprioception (B, D), part points (B, N, 3 + C), mask (B, N)) -> estimate (B, ``out_dim``):
    18, or 20 for a version-3 teacher (``estimate_dim``).

    PointNet with part centroids, then an MLP beside the normalised flat observation. The
    outputs are normalised; ``predict`` maps them back to metres and adds the target part's
    centroid to the target and anchor offsets. The normalisation is set from the first data
    (``set_normalisation``) and saved with the weights.

    ``votes``: the target point is the softmax-weighted mean of the target part's points'
    votes (position + predicted offset) wherever one is in view, the regression elsewhere."""

    def __init__(self, flat_dim: int, point_dim: int, target_class: int, hidden=(256, 256), votes: bool = False,
                 near_clip: tuple[float, float] | None = None, out_dim: int = ESTIMATE_DIM):
        super().__init__()
        if out_dim not in (estimate_dim(2), estimate_dim(3)):
            raise ValueError(f"out_dim must be {estimate_dim(2)} or {estimate_dim(3)} (estimate_dim), got {out_dim}")
        self.out_dim = out_dim
        self.near_clip = checked_near_clip(near_clip)
        """(d, r): where the estimated target lies within d of the tool and the target part is in
        view, its learned offset from the part's centroid is shortened to at most r (a rule at
        estimation time, not a weight; ``results/distill/README.md``, "The offset clipped near
        the handle")."""
        if not 0 <= target_class < point_dim - 3:
            raise ValueError(f"target_class {target_class} is not one of the {point_dim - 3} part classes")
        self.flat_dim, self.point_dim, self.target_class, self.votes = flat_dim, point_dim, target_class, votes
        self.pointnet = PointNet(point_dim, centroids=True)
        self.body = mlp(self.pointnet.feature_dim + flat_dim, hidden)
        self.out = nn.Linear(hidden[-1], out_dim)
        if votes:  # per point: its feature beside the global one -> offset (3) and weight logit (1)
            self.vote = nn.Sequential(mlp(self.pointnet.point_dim + hidden[-1], (128,)), nn.Linear(128, 4))
        for name, dim in (("x_mean", flat_dim), ("x_std", flat_dim), ("y_mean", out_dim), ("y_std", out_dim)):
            self.register_buffer(name, torch.zeros(dim) if "mean" in name else torch.ones(dim))

    def centroid(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The target part's sampled points' mean (B, 3) in the tool frame; zero if none is in view."""
        w = points[..., 3 + self.target_class].float() * mask.float()
        return torch.einsum("bn,bnd->bd", w, points[..., :3].float()) / w.sum(1, keepdim=True).clamp_min(1.0)

    def offset(self, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """What ``predict`` adds to the de-normalised output (B, out_dim): the centroid on the
        target and anchor rows, zero elsewhere."""
        return self._placed(self.centroid(points, mask))

    def _placed(self, c: torch.Tensor) -> torch.Tensor:
        """A centroid (B, 3) on the target and anchor rows of an (B, out_dim) estimate."""
        place = torch.zeros(3, self.out_dim, dtype=c.dtype, device=c.device)  # (3, out_dim): centroid -> its rows
        for s in _OFFSET_FROM_CENTROID:
            place[:, s] = torch.eye(3, dtype=c.dtype, device=c.device)
        return c @ place

    def set_normalisation(self, flat: np.ndarray, points: np.ndarray, mask: np.ndarray, targets: np.ndarray) -> None:
        with torch.no_grad():
            f, y = torch.as_tensor(flat), torch.as_tensor(targets)
            y = y - self.offset(torch.as_tensor(points), torch.as_tensor(mask))
            self.x_mean.copy_(f.mean(0)), self.x_std.copy_(f.std(0).clamp_min(1e-3))
            self.y_mean.copy_(y.mean(0)), self.y_std.copy_(y.std(0).clamp_min(1e-3))

    def forward(self, flat: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The normalised output (B, out_dim)."""
        x = (flat - self.x_mean) / self.x_std
        h = self.pointnet.point_features(points)
        g = self.body(torch.cat([self.pointnet.pool(h, points, mask), x], dim=-1))
        out = self.out(g)
        if not self.votes:
            return out
        v = self.vote(torch.cat([h, g.unsqueeze(1).expand(-1, h.shape[1], -1)], dim=-1)).float()  # (B, N, 4)
        member = points[..., 3 + self.target_class].float() * mask.float()
        logit = torch.where(member > 0, v[..., 3], torch.full_like(v[..., 3], -1e9))  # finite: an ONNX graph
        w = torch.softmax(logit, dim=1) * member  # zero everywhere when no target point is in view
        vote = torch.einsum("bn,bnd->bd", w, points[..., :3].float() + VOTE_SCALE * v[..., :3])
        vote_n = (vote - self.centroid(points, mask) - self.y_mean[0:3]) / self.y_std[0:3]
        seen = member.sum(1, keepdim=True) > 0
        return torch.cat([torch.where(seen, vote_n, out[:, 0:3].float()), out[:, 3:].float()], dim=-1)

    def normalised_target(self, targets: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """True estimate targets (B, out_dim) in the output's normalised space (the loss's)."""
        return (targets - self.offset(points, mask) - self.y_mean) / self.y_std

    def unclipped_estimate(self, flat: torch.Tensor, points: torch.Tensor,
                           mask: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """The estimate (B, out_dim) before ``near_clip``, and the target part's centroid (B, 3) it is placed on."""
        c = self.centroid(points, mask)
        return self(flat, points, mask) * self.y_std + self.y_mean + self._placed(c), c

    def estimate(self, flat: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        """The estimate (B, out_dim) in metres, unit vectors and joint units (what an exported
        graph computes; ``predict`` without gradients)."""
        est, c = self.unclipped_estimate(flat, points, mask)
        if self.near_clip is None:
            return est
        d, r = self.near_clip
        seen = (points[..., 3 + self.target_class] * mask).sum(1, keepdim=True) > 0
        near = seen & (est[:, 0:3].norm(dim=1, keepdim=True) < d)  # the target in the tool frame: its distance
        return torch.cat([torch.where(near, shortened_offset(est[:, 0:3], c, r), est[:, 0:3]), est[:, 3:]], dim=-1)

    @torch.no_grad()
    def predict(self, flat: torch.Tensor, points: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
        return self.estimate(flat, points, mask)


def estimate_loss(est: TaskStateEstimator, flat, points, mask, targets, near_floor: float | None = None) -> torch.Tensor:
    """Mean squared error in the normalised space, every output alike; with ``near_floor``
    (m) each frame weighs 1 / max(tool-to-target distance, near_floor), the weights of the
    batch scaled to mean 1 (the near frames decide a grasp: issue 12's drawer failures are
    5-7 cm target errors on the way in)."""
    err = (est(flat, points, mask) - est.normalised_target(targets, points, mask)).pow(2)
    if near_floor is None:
        return err.mean()
    w = 1.0 / targets[:, 0:3].norm(dim=1).clamp_min(near_floor)  # targets[:, 0:3]: target in the tool frame
    return (err.mean(1) * w / w.mean()).mean()
