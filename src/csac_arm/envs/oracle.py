"""Scripted oracle: solves the tasks from the privileged state.

It proves that every task is solvable and gives reference energy and steps. Phases:
  pregrasp   joint-space move to a planned configuration with the tool a few cm in
             front of the grasp site, aligned with it, gripper open
  approach   tool onto the grasp site along its approach axis
  close      ramp the gripper closed while holding the tool on the site
  operate    move the tool along the joint's arc (revolute) or axis (prismatic): each
             step an IK solution for the tool pose carried ``lead`` ahead of the current
             joint position (nudged back onto the grasp site), near a planned path
  hold       past the goal: keep still until the part is static
If the pads lose the part during operate the oracle re-plans from the current state and
grasps again. The plan (a grasp frame, its IK solutions and the operating path) is
``envs.grasp_plan.GraspPlanner``'s. It acts through the env's own action space
(joint_delta or ee_delta). Rollouts and videos live with the experiments
(``rl.rollout.run_episode``, ``experiments.video``).
"""

from __future__ import annotations

import mujoco
import numpy as np

from . import kinematics, robot
from .base import ArmTaskEnv
from .grasp_plan import APPROACH_GRIP, PREGRASP_DIST, GraspPlanner

PREGRASP_TOL = 0.03  # rad: pregrasp configuration reached
APPROACH_STEP = 0.015  # m per step along the approach axis: slow enough not to push the part
CLOSE_RAMP = 3  # steps over which the finger target goes from open to closed
SITE_BLEND = 0.3  # per step, how much of the hand's drift off the grasp site to correct
MAX_REGRASPS = 2
LOST_STEPS = 2  # steps without a pad on the part before the grasp counts as lost
TRACK_IK_ITERS = 25  # iterations of a tracking IK solve (from the current configuration)
PREGRASP_POSE_TOL = (0.01, 0.05)  # (m, rad): the pregrasp pose counts as reached
GRASP_REACHED = 0.006  # m: the tool is on the grasp site, start closing
LEAD_HINGE = 0.15  # rad: how far ahead of the door's or valve's angle the operate pose is carried
LEAD_SLIDE = 0.04  # m: the same for a drawer
# ee_delta, doors and valves: the operate action's scale. Its full 2 cm / 0.1 rad per step
# swings a door twice as fast as joint_delta's joint cap lets it, and the pads slip off.
EE_OPERATE_SPEED = 0.4
# Phases read from the state (phase_from_state=True):
GRIPPED = 0.2  # gripper closed at least this far (action units, -1 open .. +1 closed) with a pad on the part
APPROACH_LATERAL = 0.02  # m: the tool is on the approach line (off it by less than this)
APPROACH_ROT = 0.2  # rad: ... and aligned with the grasp frame
MISSED_GRIP = 0.8  # fingers closed this far with no pad on the part: the grasp missed
CLOSE_REACH = 0.015  # m: the tool is on the grasp site: keep closing (the squeeze nudges the hand)
REPLAN_SITE_MOVED = 0.02  # m: the grasp site moved this far from where the plan was made: plan anew


class ScriptedOracle(GraspPlanner):
    """Call ``reset(env)`` after each env reset, then ``act()`` each step."""

    def __init__(self, lead: float | None = None, close_steps: int = 4, goal_margin: float = 1.0,
                 hold_at: float = 0.96, phase_from_state: bool = False):
        # phase_from_state: read the phase from the state every step (gripper closure, pads
        # on the part, the tool's pose against the grasp frame) instead of keeping it from
        # step to step, so that the oracle acts sensibly from any state, e.g. one a learner
        # reached (DAgger labels), and is a function of the state within an episode.
        self.phase_from_state = phase_from_state
        self.lead = lead
        self.close_steps = close_steps
        self.goal_margin = goal_margin
        self.hold_at = hold_at  # progress at which to stop and let the part come to rest

    def reset(self, env) -> None:
        env = env.unwrapped
        if not isinstance(env, ArmTaskEnv):
            raise ValueError("the oracle drives csac_arm task envs only")
        if env.scene.grasp_site < 0:
            raise ValueError(f"object {env.scene.obj.name!r} has no grasp site: the oracle cannot plan a grasp")
        self._bind(env)
        self._regrasps = 0
        self._start()

    def _start(self) -> None:
        """Plan a grasp from the current state and go for it."""
        self.phase, self._count, self._lost = "pregrasp", 0, 0
        self._plan()
        self._plan_site = self._site_frame()[0]

    def _grip(self) -> float:
        """The fingers' closure now in action units (-1 open, +1 closed)."""
        q = float(np.mean(self.env.data.qpos[self.env.scene.finger_qpos]))
        return 1.0 - 2.0 * q / robot.FINGER_TRAVEL

    def _state_phase(self) -> str:
        """The phase the state is in: gripped -> operate (hold past hold_at); tool on the
        site -> close; tool on the approach line or at the pregrasp pose -> approach; else
        pregrasp (planned anew if the grasp site moved since the plan)."""
        env = self.env
        if env.pads_touching() >= 1 and self._grip() > GRIPPED:
            q_ref, q_goal = env.goal
            progress = (float(env.data.qpos[env.scene.obj_qpos]) - q_ref) / (q_goal - q_ref)
            return "hold" if progress >= self.hold_at else "operate"
        if self._grip() > MISSED_GRIP:  # closed on nothing: open and come in again
            return "pregrasp"
        site, rot = self._grasp_pose(0.0)
        tcp, tcp_rot = self._tool_frame()
        closing = self.phase in ("close", "operate", "hold")
        if np.linalg.norm(site - tcp) < (CLOSE_REACH if closing else GRASP_REACHED):
            return "close"
        d = tcp - site
        back = -float(np.dot(d, rot[:, 2]))
        lateral = float(np.linalg.norm(d + back * rot[:, 2]))
        rot_err = float(np.linalg.norm(kinematics.orientation_error(rot, tcp_rot)))
        if -0.015 < back < PREGRASP_DIST + 0.01 and lateral < APPROACH_LATERAL and rot_err < APPROACH_ROT:
            return "approach"
        if np.linalg.norm(site - self._plan_site) > REPLAN_SITE_MOVED:
            self._plan()
            self._plan_site = site
        return "pregrasp"

    # ------------------------------------------------------------------ control
    def _joint_action(self, q_des: np.ndarray, grip: float) -> np.ndarray:
        """Move the joint targets towards ``q_des``, all joints scaled together so the arm
        follows the straight joint-space line (the one the plan checked for collisions)."""
        env = self.env
        if env.control_mode == "ee_delta":  # no joint-space moves there: move the commanded tool pose
            return self._action_to(*self._fk(q_des), grip, self._fk(env.joint_targets))
        a = (q_des - env.joint_targets) / env.cfg.max_joint_delta
        a = a / max(1.0, float(np.max(np.abs(a))))
        return np.concatenate([a, [grip]])

    def _fk(self, q_arm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The tool pose with the arm at ``q_arm`` (the rest of the state as now)."""
        s, sc = self._scratch, self.env.scene
        s.qpos[:] = self.env.data.qpos
        s.qpos[sc.arm_qpos] = q_arm
        mujoco.mj_kinematics(sc.model, s)
        return s.site_xpos[sc.tcp_site].copy(), s.site_xmat[sc.tcp_site].reshape(3, 3).copy()

    def _action_to(self, pos: np.ndarray, rot: np.ndarray, grip: float,
                   start: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """ee_delta: the move from ``start`` (default: the measured tool pose) to the pose as the
        action. The env applies it to the commanded pose, so from the measured pose this is the
        same integral tracking as joint_delta's ``_track`` (no standing error under load)."""
        cfg = self.env.cfg
        tcp, tcp_rot = self._tool_frame() if start is None else start
        rot_err = kinematics.orientation_error(rot, tcp_rot)
        a = np.concatenate([(pos - tcp) / cfg.ee_max_pos_delta, rot_err / cfg.ee_max_rot_delta])
        a = a / max(1.0, float(np.max(np.abs(a))))  # scaled as a whole: clipping would bend the path
        return np.concatenate([a, [grip]])

    def _track(self, pos: np.ndarray, rot: np.ndarray, grip: float, rest: np.ndarray) -> np.ndarray:
        """Go to a tool pose through a short IK solve seeded by the current configuration and
        pulled towards ``rest``: unlike one IK step it neither stalls near the wrist's
        singularity nor runs a joint into its limit."""
        if self.env.control_mode == "ee_delta":
            return self._action_to(pos, rot, grip)
        env = self.env
        q_now = env.data.qpos[env.scene.arm_qpos].copy()
        q_des, _ = self._ik(pos, rot, q_now, rest=rest, iters=TRACK_IK_ITERS)
        # Step the targets by the change from the *actual* configuration: the servos sit a
        # little off their targets (load, contact), and stepping from the targets would
        # leave that offset as a standing error of several mm at the tool.
        a = (q_des - q_now) / env.cfg.max_joint_delta
        a = a / max(1.0, float(np.max(np.abs(a))))
        return np.concatenate([a, [grip]])

    def _tool_error(self, pos: np.ndarray, rot: np.ndarray) -> tuple[float, float]:
        sc, d = self.env.scene, self.env.data
        pe = float(np.linalg.norm(pos - d.site_xpos[sc.tcp_site]))
        re = float(np.linalg.norm(kinematics.orientation_error(rot, d.site_xmat[sc.tcp_site].reshape(3, 3))))
        return pe, re

    # ------------------------------------------------------------------ phases
    def _pregrasp(self) -> np.ndarray | None:
        qpos = self.env.data.qpos[self.env.scene.arm_qpos]
        # Done once near the planned configuration or at the pose (in ee_delta the arm may
        # reach it in another configuration: the wrist's null space).
        pe, re = self._tool_error(*self._grasp_pose(PREGRASP_DIST))
        if np.max(np.abs(qpos - self._q_pre)) < PREGRASP_TOL or (pe < PREGRASP_POSE_TOL[0] and re < PREGRASP_POSE_TOL[1]):
            self.phase = "approach"
            return None
        return self._joint_action(self._q_pre, -1.0 if self._regrasps else APPROACH_GRIP)

    def _approach(self) -> np.ndarray:
        site, rot = self._grasp_pose(0.0)
        tcp, _ = self._tool_frame()
        back = float(np.dot(site - tcp, rot[:, 2]))  # how far the tool still is behind the site
        pos = site - max(0.0, back - APPROACH_STEP) * rot[:, 2]
        if np.linalg.norm(site - tcp) < GRASP_REACHED:
            self.phase = "close"
        return self._track(pos, rot, APPROACH_GRIP, self._q_grasp)

    def _close(self) -> np.ndarray:
        # Ramp the finger target: a full-force snap moves the pads so fast (metres per
        # second) that they tunnel through a thin bar or rim instead of squeezing it.
        pos, rot = self._grasp_pose(0.0)
        if self.phase_from_state:  # the ramp from the fingers' closure now
            step = (1.0 - APPROACH_GRIP) / CLOSE_RAMP
            return self._track(pos, rot, min(1.0, max(APPROACH_GRIP, self._grip()) + step), self._q_grasp)
        self._count += 1
        if self._count >= self.close_steps:
            self.phase = "operate"
        frac = min(1.0, self._count / CLOSE_RAMP)
        return self._track(pos, rot, APPROACH_GRIP + frac * (1.0 - APPROACH_GRIP), self._q_grasp)

    def _grasp_lost(self) -> bool:
        self._lost = self._lost + 1 if self.env.pads_touching() == 0 else 0
        return self._lost >= LOST_STEPS

    def _operate(self) -> np.ndarray:
        env, sc = self.env, self.env.scene
        q = float(env.data.qpos[sc.obj_qpos])
        q_ref, q_goal = env.goal
        goal = q_ref + self.goal_margin * (q_goal - q_ref)
        lead = self.lead if self.lead is not None else (LEAD_HINGE if sc.hinge else LEAD_SLIDE)
        delta = float(np.clip(goal - q, -lead, lead))
        # The hand's pose carried along, pulled part of the way back onto the grasp site so
        # that a slow drift off the handle does not add up over the pull.
        pos, rot = self._moved_pose(*self._tool_frame(), delta)
        site_pos, site_rot = self._moved_pose(*self._grasp_pose(0.0), delta)
        pos = pos + SITE_BLEND * (site_pos - pos)
        rot = kinematics.axis_rotation_vec(SITE_BLEND * kinematics.orientation_error(site_rot, rot)) @ rot
        a = self._track(pos, rot, 1.0, self._path_config(q + delta))
        if self.env.control_mode == "ee_delta" and sc.hinge:
            a[:6] *= EE_OPERATE_SPEED
        return a

    def act(self, obs=None) -> np.ndarray:
        env = self.env
        if self.phase_from_state:
            self.phase = self._state_phase()
            if self.phase == "pregrasp":
                return self._joint_action(self._q_pre, APPROACH_GRIP)
            if self.phase == "operate":
                return self._operate()
        if self.phase == "pregrasp":
            a = self._pregrasp()
            if a is not None:
                return a
        if self.phase == "approach":
            return self._approach()
        if self.phase == "close":
            return self._close()
        q_ref, q_goal = env.goal
        progress = (float(env.data.qpos[env.scene.obj_qpos]) - q_ref) / (q_goal - q_ref)
        if self.phase == "operate" and progress >= self.hold_at:
            self.phase = "hold"
        if self.phase == "hold":
            pos, rot = self._tool_frame()
            return self._track(pos, rot, 1.0, env.data.qpos[env.scene.arm_qpos].copy())
        if self._grasp_lost() and self._regrasps < MAX_REGRASPS:
            self._regrasps += 1
            self._start()
            return self.act(obs)
        return self._operate()
