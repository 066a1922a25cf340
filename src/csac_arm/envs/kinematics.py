"""Inverse kinematics of the tool centre point, the project's one IK: a differential-IK
QP per step on mink (frame task, posture task, joint-position and per-step limits).

Used by the ``ee_delta`` control mode (one step per control step), by the scripted
oracle (plans and tracking) and by the perception data generator (camera poses).
"""

from __future__ import annotations

import daqp
import mink
import mujoco
import numpy as np


def orientation_error(r_des: np.ndarray, r_cur: np.ndarray) -> np.ndarray:
    """Rotation vector (3,) taking ``r_cur`` to ``r_des`` (both 3x3), in the world frame."""
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, (r_des @ r_cur.T).reshape(-1))
    vel = np.empty(3)
    mujoco.mju_quat2Vel(vel, quat, 1.0)
    return vel


SOLVE_PATIENCE, SOLVE_PROGRESS = 4, 0.9  # a solve has stalled when 4 steps shrank its error by less than a tenth


class ArmIK:
    """Differential IK of the tool centre point on mink: each step one QP over the arm's
    joint change dq,

        min  ||W_f (J dq - e_tool)||^2 + ||W_p (dq - (q_posture - q))||^2 + damping ||dq||^2
        s.t. arm joint-position limits, |dq_i| <= max_step,

    with a frame task on the tool site (position and orientation) and a posture task on
    the 7 arm joints that, being light, mostly acts in the frame task's null space (the
    wrist's redundancy). ``step`` is one such QP (the ``ee_delta`` control mode);
    ``solve`` iterates it to convergence (the oracle's plans and tracking, camera poses).
    Owns its own MjData (mink's Configuration), so it never disturbs the env's.
    """

    def __init__(self, model: mujoco.MjModel, site_id: int, arm_qpos: np.ndarray, arm_dof: np.ndarray,
                 lower: np.ndarray, upper: np.ndarray, orientation_cost: float = 0.3,
                 posture_cost: float = 1e-2, damping: float = 1e-4):
        self.arm_qpos, self.arm_dof, self.site_id = np.asarray(arm_qpos), np.asarray(arm_dof), site_id
        self.orientation_cost = orientation_cost
        self.configuration = mink.Configuration(model)
        self.frame = mink.FrameTask(site_id, "site", position_cost=1.0, orientation_cost=orientation_cost)
        cost = np.zeros(model.nv)
        cost[self.arm_dof] = posture_cost
        self.posture = mink.PostureTask(model, cost=cost)
        self.lower, self.upper = np.asarray(lower, dtype=np.float64), np.asarray(upper, dtype=np.float64)
        self._no_rows = np.zeros((0, len(self.arm_dof)))
        self._sense = np.zeros(len(self.arm_dof), dtype=np.int32)
        self.damping = damping

    def tool_pose(self) -> tuple[np.ndarray, np.ndarray]:
        """The tool site's (position (3,), rotation (3, 3)) at the last configuration."""
        d = self.configuration.data
        return d.site_xpos[self.site_id].copy(), d.site_xmat[self.site_id].reshape(3, 3).copy()

    def _dq(self, pos: np.ndarray, rot: np.ndarray | None, posture: np.ndarray | None,
            max_step: float) -> np.ndarray:
        """One QP at the configuration last set with ``configuration.update``."""
        c = self.configuration
        self.frame.set_orientation_cost(0.0 if rot is None else self.orientation_cost)
        if rot is None:  # position only: the orientation target is the current one, at no cost
            rot = c.data.site_xmat[self.site_id].reshape(3, 3)
        self.frame.set_target(mink.SE3.from_rotation_and_translation(mink.SO3.from_matrix(rot), pos))
        tasks = [self.frame]
        if posture is not None:
            target = c.q.copy()
            target[self.arm_qpos] = posture
            self.posture.set_target(target)
            tasks.append(self.posture)
        # The QP over the arm's dofs only: no task moves the other dofs (fingers, the object's
        # joint: zero Jacobian columns, zero posture cost), so their rows and columns of H are
        # the damping alone and they drop out exactly. The limits are then simple bounds,
        # which daqp takes natively: the joint-position limits and the per-step cap as one box,
        # clipped so that from outside a limit it still admits the move back in.
        problem = mink.build_ik(c, tasks, 1.0, self.damping, limits=[])
        a = self.arm_dof
        h = np.ascontiguousarray(problem.P[np.ix_(a, a)])
        f = np.ascontiguousarray(problem.q[a])
        q = c.q[self.arm_qpos]
        upper = np.clip(self.upper - q, -max_step, max_step)
        lower = np.clip(self.lower - q, -max_step, max_step)
        dq, _, flag, _ = daqp.solve(h, f, self._no_rows, upper, lower, self._sense)
        if flag < 0:  # infeasible cannot happen with this box (lower <= upper): be loud if it does
            raise RuntimeError(f"the IK's QP failed (daqp exit flag {flag})")
        return dq

    def step(self, qpos: np.ndarray, pos: np.ndarray, rot: np.ndarray | None, posture: np.ndarray | None = None,
             max_step: float = np.inf) -> np.ndarray:
        """The arm's joint change (7,) that best takes the tool from its pose at ``qpos``
        (the full qpos) to (pos, rot) in one step, each joint moving at most ``max_step``."""
        self.configuration.update(qpos)
        return self._dq(pos, rot, posture, max_step)

    def step_tool(self, qpos: np.ndarray, dpos: np.ndarray, drot: np.ndarray, posture: np.ndarray | None = None,
                  max_step: float = np.inf) -> np.ndarray:
        """``step`` towards the tool's pose at ``qpos`` moved by ``dpos`` (world frame) and
        turned by the rotation vector ``drot`` (world frame)."""
        self.configuration.update(qpos)
        pos, rot = self.tool_pose()
        return self._dq(pos + dpos, axis_rotation_vec(drot) @ rot, posture, max_step)

    def solve(self, qpos: np.ndarray, pos: np.ndarray, rot: np.ndarray | None, posture: np.ndarray | None = None,
              iters: int = 100, tol: float = 1e-4, max_step: float = 0.3) -> tuple[np.ndarray, float, float]:
        """Iterate ``step`` from ``qpos`` (the full qpos; the arm's part is the seed) until
        the tool is within ``tol`` (m + 0.1 * rad) of the pose, or stops getting closer.

        The posture task steers the solve while it is far (which branch of the redundant
        arm it lands on); once the error stops shrinking (by a tenth over SOLVE_PATIENCE steps) the posture is
        dropped, because its pull would otherwise hold the tool a millimetre or so off.

        Returns (arm q (7,), final position error (m), final orientation error (rad)).
        """
        q = np.array(qpos, dtype=np.float64)
        c = self.configuration
        history: list[float] = []
        for _ in range(iters):
            c.update(q)
            pe, re = self._errors(pos, rot)
            err = pe + 0.1 * re
            if err < tol:
                break
            history.append(err)
            if len(history) > SOLVE_PATIENCE and err > SOLVE_PROGRESS * history[-1 - SOLVE_PATIENCE]:  # stalled
                if posture is None:
                    break
                posture, history = None, []
            q[self.arm_qpos] += self._dq(pos, rot, posture, max_step)
        else:
            c.update(q)
            pe, re = self._errors(pos, rot)
        return q[self.arm_qpos].copy(), pe, re

    def _errors(self, pos: np.ndarray, rot: np.ndarray | None) -> tuple[float, float]:
        tcp, tcp_rot = self.tool_pose()
        re = 0.0 if rot is None else float(np.linalg.norm(orientation_error(rot, tcp_rot)))
        return float(np.linalg.norm(pos - tcp)), re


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
