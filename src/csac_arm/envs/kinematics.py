"""Damped least-squares inverse kinematics of the tool centre point.

Used by the ``ee_delta`` control mode (one step per control step) and by the scripted
oracle. Works on any MjData, so planners can iterate on a scratch copy.
"""

from __future__ import annotations

import mujoco
import numpy as np


def orientation_error(r_des: np.ndarray, r_cur: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) taking ``r_cur`` to ``r_des`` (both 3x3), in the world frame."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (r_des @ r_cur.T).reshape(-1))
    vel = np.empty(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


def dls_step(model: mujoco.MjModel, data: mujoco.MjData, site_id: int, dof_ids: np.ndarray,
             pos_err: np.ndarray, rot_err: np.ndarray | None, damping: float,
             rest: np.ndarray | None = None) -> np.ndarray:
    """One damped least-squares step dq (len(dof_ids),) reducing the site pose error.

    ``data`` must have up-to-date kinematics (mj_kinematics + mj_comPos, or mj_forward).
    With ``rot_err=None`` only the position is controlled.
    dq = J^T (J J^T + damping^2 I)^-1 e, plus, when ``rest`` (a joint-space step
    towards a preferred posture) is given, its projection on J's null space.
    """
    jacp = np.zeros((3, model.nv))
    jacr = np.zeros((3, model.nv))
    mujoco.mj_jacSite(model, data, jacp, jacr, site_id)
    if rot_err is None:
        jac, err = jacp[:, dof_ids], pos_err
    else:
        jac = np.vstack([jacp[:, dof_ids], jacr[:, dof_ids]])
        err = np.concatenate([pos_err, rot_err])
    inv = np.linalg.solve(jac @ jac.T + damping**2 * np.eye(len(err)), np.eye(len(err)))
    dq = jac.T @ (inv @ err)
    if rest is not None:
        dq += rest - jac.T @ (inv @ (jac @ rest))
    return dq


def solve_ik(model: mujoco.MjModel, data: mujoco.MjData, site_id: int, qpos_ids: np.ndarray,
             dof_ids: np.ndarray, pos: np.ndarray, rot: np.ndarray | None,
             lower: np.ndarray, upper: np.ndarray, iters: int = 100, damping: float = 0.05,
             tol: float = 1e-4, rest: np.ndarray | None = None, rest_gain: float = 0.0
             ) -> tuple[np.ndarray, float, float]:
    """Iterate DLS on ``data`` (modified in place) from its current qpos; clamp to limits.
    With ``rest``, a null-space pull of ``rest_gain`` towards that posture.

    Returns (q (n,), final position error (m), final orientation error (rad)).
    """
    err_norm = np.inf
    for _ in range(iters):
        mujoco.mj_kinematics(model, data)
        mujoco.mj_comPos(model, data)
        pos_err = pos - data.site_xpos[site_id]
        rot_err = None if rot is None else orientation_error(rot, data.site_xmat[site_id].reshape(3, 3))
        err_norm = float(np.linalg.norm(pos_err)) + (0.0 if rot_err is None else 0.1 * float(np.linalg.norm(rot_err)))
        if err_norm < tol:
            break
        pull = None if rest is None else rest_gain * (rest - data.qpos[qpos_ids])
        dq = dls_step(model, data, site_id, dof_ids, pos_err, rot_err, damping, pull)
        data.qpos[qpos_ids] = np.clip(data.qpos[qpos_ids] + dq, lower, upper)
    mujoco.mj_kinematics(model, data)
    rot_final = 0.0 if rot is None else float(np.linalg.norm(
        orientation_error(rot, data.site_xmat[site_id].reshape(3, 3))))
    return data.qpos[qpos_ids].copy(), float(np.linalg.norm(pos - data.site_xpos[site_id])), rot_final


def tool_rotation(approach: np.ndarray, finger_axis: np.ndarray) -> np.ndarray:
    """Tool frame (3x3, columns x, y, z) with z along ``approach`` and x along the
    component of ``finger_axis`` orthogonal to it (the fingers' closing axis)."""
    z = approach / np.linalg.norm(approach)
    x = finger_axis - np.dot(finger_axis, z) * z
    x = x / np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix (3, 3) of ``angle`` about the unit ``axis``."""
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


def axis_rotation_vec(vec: np.ndarray) -> np.ndarray:
    """Rotation matrix of a rotation vector (axis times angle)."""
    angle = float(np.linalg.norm(vec))
    if angle < 1e-12:
        return np.eye(3)
    return axis_rotation(vec / angle, angle)
