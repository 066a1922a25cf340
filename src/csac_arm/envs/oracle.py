"""Scripted oracle: solves the tasks from the privileged state.

It proves that every task is solvable and gives reference energy and steps. Phases:
  pregrasp   tool 10 cm in front of the grasp site, aligned with it, gripper open
  approach   tool onto the grasp site
  close      close the gripper for a few steps
  operate    move the tool along the joint's arc (revolute) or axis (prismatic):
             each step the tool's target is its current pose moved by the joint
             motion of ``lead`` beyond the current joint position
  hold       past the goal: keep still until the part is static
The grasp frame may be pitched downwards about one of its symmetry axes so that the
wrist stays reachable for this arm's long tool (joint6 to TCP is 0.49 m).
It acts through the env's own action space (joint_delta or ee_delta).
"""

from __future__ import annotations

import mujoco
import numpy as np

from . import kinematics, robot
from .base import ArmTaskEnv

PREGRASP_DIST = 0.10  # m
MIN_WRIST_REACH = 0.44  # m: joint6 at least this far from the shoulder (joint4 limit: 0.41)
PITCHES = np.radians(np.arange(0, 65, 5))
APPROACH_GRIP = 0.0  # gripper action while approaching: 70 mm open, clear of the face
CLOSE_RAMP = 3  # steps over which the finger target goes from open to closed
DLS_DAMPING = 0.25


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    quat = np.empty(4)
    mujoco.mju_axisAngle2Quat(quat, axis, angle)
    mat = np.empty(9)
    mujoco.mju_quat2Mat(mat, quat)
    return mat.reshape(3, 3)


class ScriptedOracle:
    """Call ``reset(env)`` after each env reset, then ``act()`` each step."""

    def __init__(self, lead: float | None = None, close_steps: int = 5, goal_margin: float = 1.0,
                 rest_gain: float = 0.05, hold_at: float = 0.96):
        self.lead = lead
        self.close_steps = close_steps
        self.goal_margin = goal_margin
        self.rest_gain = rest_gain
        self.hold_at = hold_at  # progress at which to stop and let the part come to rest

    def reset(self, env) -> None:
        env = env.unwrapped
        if not isinstance(env, ArmTaskEnv):
            raise ValueError("the oracle drives csac_arm task envs only")
        if env.scene.grasp_site < 0:
            raise ValueError(f"object {env.scene.obj.name!r} has no grasp site: the oracle cannot plan a grasp")
        self.env = env
        self.phase, self._count = "pregrasp", 0
        self._scratch = mujoco.MjData(env.scene.model)
        self._flip = None
        self._plan()

    # ------------------------------------------------------------------ geometry
    def _site_frame(self) -> tuple[np.ndarray, np.ndarray]:
        sc, d = self.env.scene, self.env.data
        return d.site_xpos[sc.grasp_site].copy(), d.site_xmat[sc.grasp_site].reshape(3, 3).copy()

    def _pitch_rotation(self, rot: np.ndarray, pitch: float) -> np.ndarray:
        """``rot`` turned by ``pitch`` about its more horizontal x or y axis, so that the
        approach axis (z) tilts downwards (both are symmetry axes of the grasp)."""
        k = 0 if abs(rot[2, 0]) < abs(rot[2, 1]) else 1
        axis = rot[:, k]
        turned = axis_rotation(axis, pitch) @ rot
        if turned[2, 2] > rot[2, 2] and pitch > 0:
            turned = axis_rotation(axis, -pitch) @ rot
        return turned

    def _ik(self, pos: np.ndarray, rot: np.ndarray, seed: np.ndarray) -> tuple[np.ndarray, bool]:
        env, sc, s = self.env, self.env.scene, self._scratch
        s.qpos[:] = env.data.qpos
        s.qpos[sc.arm_qpos] = seed
        lim = env.limits
        q, pe, re = kinematics.solve_ik(sc.model, s, sc.tcp_site, sc.arm_qpos, sc.arm_dof, pos, rot, lim.lower,
                                        lim.upper, iters=150, damping=0.03, rest=seed, rest_gain=0.02)
        margin = np.minimum(q - lim.lower, lim.upper - q)[:6].min()
        return q, bool(pe < 3e-3 and re < 0.03 and margin > 0.05)

    def _plan(self) -> None:
        """Pick the smallest pitch for which the pregrasp, grasp and final tool poses all
        have IK solutions inside the joint limits; keep their joint configurations."""
        env = self.env
        q_ref, q_goal = env.goal
        q_now = float(env.data.qpos[env.scene.obj_qpos])
        seed = env.data.qpos[env.scene.arm_qpos].copy()
        self._pitch, self._q_pre, self._q_grasp = float(PITCHES[0]), seed, seed
        for pitch in PITCHES:
            self._pitch, self._flip = float(pitch), None
            pre = self._grasp_pose(PREGRASP_DIST)
            q_pre, ok1 = self._ik(*pre, seed)
            if not ok1:
                continue
            grasp = self._grasp_pose(0.0)
            q_grasp, ok2 = self._ik(*grasp, q_pre)
            final = self._moved_pose(*grasp, q_goal - q_now)
            _, ok3 = self._ik(*final, q_grasp)
            if ok2 and ok3:
                self._q_pre, self._q_grasp = q_pre, q_grasp
                return
        self._pitch, self._flip = float(PITCHES[len(PITCHES) // 2]), None  # nothing fits: try a middle pitch

    def _grasp_pose(self, back: float) -> tuple[np.ndarray, np.ndarray]:
        pos, rot = self._site_frame()
        rot = self._pitch_rotation(rot, self._pitch)
        if self._flip is None:  # the gripper is symmetric: pick the finger sign nearer the hand's
            tcp = self.env.data.site_xmat[self.env.scene.tcp_site].reshape(3, 3)
            self._flip = float(np.dot(tcp[:, 0], rot[:, 0])) < 0
        if self._flip:
            rot = rot @ np.diag([-1.0, -1.0, 1.0])
        return pos - back * rot[:, 2], rot

    def _moved_tool_pose(self, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """The tool's current pose carried along by the joint moving by ``delta``."""
        sc, d = self.env.scene, self.env.data
        return self._moved_pose(d.site_xpos[sc.tcp_site].copy(), d.site_xmat[sc.tcp_site].reshape(3, 3).copy(), delta)

    def _moved_pose(self, pos: np.ndarray, rot: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """A pose rigidly carried along by the operated joint moving by ``delta``."""
        sc, d = self.env.scene, self.env.data
        axis, anchor = d.xaxis[sc.obj_joint].copy(), d.xanchor[sc.obj_joint].copy()
        if not sc.hinge:
            return pos + delta * axis, rot
        turn = axis_rotation(axis, delta)
        return anchor + turn @ (pos - anchor), turn @ rot

    # ------------------------------------------------------------------ control
    def _joint_action(self, q_des: np.ndarray, grip: float) -> np.ndarray:
        env = self.env
        if env.control_mode == "ee_delta":  # no joint-space moves there: go through the pose
            s, sc = self._scratch, env.scene
            s.qpos[sc.arm_qpos] = q_des
            mujoco.mj_kinematics(sc.model, s)
            return self._action_to(s.site_xpos[sc.tcp_site].copy(), s.site_xmat[sc.tcp_site].reshape(3, 3).copy(), grip)
        a = (q_des - env.joint_targets) / env.cfg.max_joint_delta
        return np.clip(np.concatenate([a, [grip]]), -1.0, 1.0)

    def _action_to(self, pos: np.ndarray, rot: np.ndarray, grip: float, rest: np.ndarray | None = None) -> np.ndarray:
        env, sc = self.env, self.env.scene
        d = env.data
        pos_err = pos - d.site_xpos[sc.tcp_site]
        rot_err = kinematics.orientation_error(rot, d.site_xmat[sc.tcp_site].reshape(3, 3))
        cfg = env.cfg
        if env.control_mode == "ee_delta":
            a = np.concatenate([pos_err / cfg.ee_max_pos_delta, rot_err / cfg.ee_max_rot_delta, [grip]])
            return np.clip(a, -1.0, 1.0)
        s = self._scratch
        s.qpos[:] = d.qpos
        mujoco.mj_kinematics(sc.model, s)
        mujoco.mj_comPos(sc.model, s)
        qpos = d.qpos[sc.arm_qpos]
        pull = None if rest is None else self.rest_gain * (rest - qpos)
        dq = kinematics.dls_step(sc.model, s, sc.tcp_site, sc.arm_dof, pos_err, rot_err, DLS_DAMPING, pull)
        peak = np.max(np.abs(dq)) / cfg.max_joint_delta
        dq = dq / peak if peak > 1.0 else dq
        a = (qpos + dq - env.joint_targets) / cfg.max_joint_delta
        return np.clip(np.concatenate([a, [grip]]), -1.0, 1.0)

    def _tool_error(self, pos: np.ndarray, rot: np.ndarray) -> tuple[float, float]:
        sc, d = self.env.scene, self.env.data
        pe = float(np.linalg.norm(pos - d.site_xpos[sc.tcp_site]))
        re = float(np.linalg.norm(kinematics.orientation_error(rot, d.site_xmat[sc.tcp_site].reshape(3, 3))))
        return pe, re

    def _close_grip(self) -> float:
        # Ramp the finger target: a full-force snap moves the pads so fast (metres per
        # second) that they tunnel through a thin bar or rim instead of squeezing it.
        frac = min(1.0, self._count / CLOSE_RAMP)
        return APPROACH_GRIP + frac * (1.0 - APPROACH_GRIP)

    def act(self, obs=None) -> np.ndarray:
        env, sc = self.env, self.env.scene
        if self.phase == "pregrasp":  # joint-space move to the planned configuration
            qpos = env.data.qpos[sc.arm_qpos]
            if np.max(np.abs(qpos - self._q_pre)) < 0.03:
                self.phase = "approach"
            else:
                return self._joint_action(self._q_pre, APPROACH_GRIP)
        if self.phase == "approach":
            pos, rot = self._grasp_pose(0.0)
            pe, _ = self._tool_error(pos, rot)
            if pe < 0.008:
                self.phase = "close"
            return self._action_to(pos, rot, APPROACH_GRIP, rest=self._q_grasp)
        if self.phase == "close":
            self._count += 1
            if self._count >= self.close_steps:
                self.phase = "operate"
            pos, rot = self._grasp_pose(0.0)
            return self._action_to(pos, rot, self._close_grip(), rest=self._q_grasp)
        q = float(env.data.qpos[sc.obj_qpos])
        q_ref, q_goal = env.goal
        goal = q_ref + self.goal_margin * (q_goal - q_ref)
        if self.phase == "operate" and (q - q_ref) / (q_goal - q_ref) >= self.hold_at:
            self.phase = "hold"
        if self.phase == "hold":
            pos = env.data.site_xpos[sc.tcp_site].copy()
            rot = env.data.site_xmat[sc.tcp_site].reshape(3, 3).copy()
            return self._action_to(pos, rot, 1.0)
        lead = self.lead if self.lead is not None else (0.15 if sc.hinge else 0.04)
        delta = float(np.clip(goal - q, -lead, lead))
        pos, rot = self._moved_tool_pose(delta)
        return self._action_to(pos, rot, 1.0)


def run_oracle_episode(env, seed: int | None = None, options: dict | None = None, oracle: ScriptedOracle | None = None,
                       frames: list | None = None) -> dict:
    """Roll out one oracle episode; returns its metrics (success, steps, energy, cost, power)."""
    oracle = oracle or ScriptedOracle()
    obs, info = env.reset(seed=seed, options=options)
    oracle.reset(env)
    total = dict(energy=0.0, cost=0.0, power=0.0, reward=0.0)
    steps, success, first_success = 0, False, None
    while True:
        obs, reward, terminated, truncated, info = env.step(oracle.act(obs))
        steps += 1
        total["reward"] += reward
        for k in ("energy", "cost", "power"):
            total[k] += info[k]
        if frames is not None:
            frames.append(_video_frame(env, obs))
        if info.get("success") and first_success is None:
            first_success = steps
            success = True
        if terminated or truncated:
            break
    return dict(success=success, steps=steps, steps_to_success=first_success, object=env.unwrapped.scene.obj.name,
                physics_error=info.get("physics_error"), phase=oracle.phase, progress=info.get("progress"), **total)


def _video_frame(env, obs) -> np.ndarray:
    """Third-person view beside the hand camera, one uint8 frame."""
    base = env.unwrapped
    scene = base.render() if base.render_mode == "rgb_array" else None
    hand = obs["rgb"] if "rgb" in obs else base.render_hand_camera()["rgb"]
    if scene is None:
        return hand
    h = scene.shape[0]
    pad = np.zeros((h, hand.shape[1], 3), np.uint8)
    top = (h - hand.shape[0]) // 2
    pad[top:top + hand.shape[0]] = hand
    return np.concatenate([scene, pad], axis=1)
