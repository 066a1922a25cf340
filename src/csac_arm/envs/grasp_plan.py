"""The oracle's grasp planning: grasp frames, IK and collision checks, the operating path.

``GraspPlanner`` is the planning half of ``envs.oracle.ScriptedOracle`` (the phase machine
is the other). A plan picks a grasp frame, pitched downwards about one of the site's
symmetry axes (the wrist stays reachable for this arm's long tool: joint6 to TCP is 0.49 m;
knobs may also be gripped across the other diameter), whose pregrasp, grasp and whole
operating path have IK solutions inside the joint limits and whose pregrasp move and grasp
do not touch the scene.
"""

from __future__ import annotations

import mujoco
import numpy as np

from . import kinematics, robot

PREGRASP_DIST = 0.07  # m in front of the grasp site
PITCHES = np.radians(np.arange(0, 65, 5))
APPROACH_GRIP = 0.0  # gripper action while approaching: 70 mm open, clear of the face
PATH_POINTS = 8  # IK waypoints planned along the part's motion
VALVE_PLAN_FRACTION = 0.7  # valves succeed past half the turn: plan a bit beyond that
IK_POS_TOL = 3e-3  # m: a planned IK solution must put the tool this close to the pose
IK_ROT_TOL = 0.03  # rad: ... and this close in orientation
IK_LIMIT_MARGIN = 0.05  # rad: ... with joints 1-6 at least this far inside their limits
PLAN_IK_ITERS = 150  # iterations of a planning IK solve (from a far seed)


class GraspPlanner:
    """Planning state and queries for one env; ``_bind(env)`` after each reset. Subclasses
    set ``hold_at`` (the progress the operating path is planned to)."""

    hold_at: float

    def _bind(self, env) -> None:
        self.env = env
        model = env.scene.model
        self._scratch = mujoco.MjData(model)  # for FK and collision queries off the live state
        names = [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) or "" for g in range(model.ngeom)]
        self._robot_geom = np.array([n.startswith("robot/") for n in names])

    # ------------------------------------------------------------------ geometry
    def _site_frame(self) -> tuple[np.ndarray, np.ndarray]:
        sc, d = self.env.scene, self.env.data
        return d.site_xpos[sc.grasp_site].copy(), d.site_xmat[sc.grasp_site].reshape(3, 3).copy()

    def _tool_frame(self) -> tuple[np.ndarray, np.ndarray]:
        sc, d = self.env.scene, self.env.data
        return d.site_xpos[sc.tcp_site].copy(), d.site_xmat[sc.tcp_site].reshape(3, 3).copy()

    def _pitch_rotation(self, rot: np.ndarray, pitch: float) -> np.ndarray:
        """``rot`` turned by ``pitch`` about its more horizontal x or y axis, so that the
        approach axis (z) tilts downwards (both are symmetry axes of the grasp)."""
        k = 0 if abs(rot[2, 0]) < abs(rot[2, 1]) else 1
        axis = rot[:, k]
        turned = kinematics.axis_rotation(axis, pitch) @ rot
        if turned[2, 2] > rot[2, 2] and pitch > 0:
            turned = kinematics.axis_rotation(axis, -pitch) @ rot
        return turned

    def _grasp_pose(self, back: float) -> tuple[np.ndarray, np.ndarray]:
        pos, rot = self._site_frame()
        if self._roll:  # a knob is round: the fingers may close across either diameter
            rot = rot @ np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
        rot = self._pitch_rotation(rot, self._pitch)
        if self._flip is None:  # the gripper is symmetric: pick the finger sign nearer the hand's
            tcp = self.env.data.site_xmat[self.env.scene.tcp_site].reshape(3, 3)
            self._flip = float(np.dot(tcp[:, 0], rot[:, 0])) < 0
        if self._flip:
            rot = rot @ np.diag([-1.0, -1.0, 1.0])
        return pos - back * rot[:, 2], rot

    def _moved_pose(self, pos: np.ndarray, rot: np.ndarray, delta: float) -> tuple[np.ndarray, np.ndarray]:
        """A pose rigidly carried along by the operated joint moving by ``delta``."""
        sc, d = self.env.scene, self.env.data
        axis, anchor = d.xaxis[sc.obj_joint].copy(), d.xanchor[sc.obj_joint].copy()
        if not sc.hinge:
            return pos + delta * axis, rot
        turn = kinematics.axis_rotation(axis, delta)
        return anchor + turn @ (pos - anchor), turn @ rot

    # ------------------------------------------------------------------ planning
    def _ik(self, pos: np.ndarray, rot: np.ndarray, seed: np.ndarray, rest: np.ndarray | None = None,
            iters: int = PLAN_IK_ITERS) -> tuple[np.ndarray, bool]:
        """IK from ``seed`` with the posture task pulling towards ``rest`` (default: the seed)."""
        env, sc = self.env, self.env.scene
        qpos = env.data.qpos.copy()
        qpos[sc.arm_qpos] = seed
        q, pe, re = env.ik.solve(qpos, pos, rot, posture=seed if rest is None else rest, iters=iters)
        lim = env.limits
        margin = np.minimum(q - lim.lower, lim.upper - q)[:6].min()
        return q, bool(pe < IK_POS_TOL and re < IK_ROT_TOL and margin > IK_LIMIT_MARGIN)

    def _collides(self, q: np.ndarray) -> bool:
        """Whether the robot at arm configuration ``q`` (fingers open for the approach)
        touches the scene."""
        env, sc, s = self.env, self.env.scene, self._scratch
        s.qpos[:] = env.data.qpos
        s.qpos[sc.arm_qpos] = q
        s.qpos[sc.finger_qpos] = robot.FINGER_TRAVEL * (1.0 - (APPROACH_GRIP + 1.0) / 2.0)
        mujoco.mj_kinematics(sc.model, s)
        mujoco.mj_collision(sc.model, s)
        if s.ncon == 0:
            return False
        g = s.contact.geom[: s.ncon]
        return bool((self._robot_geom[g[:, 0]] | self._robot_geom[g[:, 1]]).any())

    def _sweep_collides(self, q0: np.ndarray, q1: np.ndarray, samples: int = 6) -> bool:
        return any(self._collides(q0 + t * (q1 - q0)) for t in np.linspace(0.0, 1.0, samples + 1)[1:])

    def _plan_path(self, q_grasp: np.ndarray) -> list[tuple[float, np.ndarray]] | None:
        """IK solutions of the grasp pose carried along the part's motion, each seeded by
        the previous one (one continuous branch), as (joint position, arm q) pairs."""
        env, sc = self.env, self.env.scene
        q_ref, q_goal = env.goal
        q_now = float(env.data.qpos[sc.obj_qpos])
        frac = VALVE_PLAN_FRACTION if sc.obj.relative_target else self.hold_at
        q_end = q_ref + frac * (q_goal - q_ref)
        grasp = self._grasp_pose(0.0)
        path, q_arm = [(q_now, q_grasp)], q_grasp
        for q_obj in np.linspace(q_now, q_end, PATH_POINTS + 1)[1:]:
            q_arm, ok = self._ik(*self._moved_pose(*grasp, q_obj - q_now), q_arm)
            if not ok:
                return None
            path.append((float(q_obj), q_arm))
        return path

    def _candidates(self):
        """Grasp frames to try: (pitch, roll) pairs and both finger signs."""
        knob = self.env.scene.obj.params.get("handle_type") == "knob"
        for pitch in PITCHES:
            for roll in (False, True) if knob else (False,):
                for flip in (False, True):
                    yield float(pitch), roll, flip

    def _plan(self) -> None:
        """Of the grasp frames whose pregrasp is reachable, take the one with the shortest
        pregrasp move (the largest joint change: joints move at most 1 rad/s) for which the
        grasp and the operating path are reachable too and the moves there are free."""
        env = self.env
        seed = env.data.qpos[env.scene.arm_qpos].copy()
        pres = []
        for pitch, roll, flip in self._candidates():
            self._pitch, self._roll, self._flip = pitch, roll, flip
            q_pre, ok = self._ik(*self._grasp_pose(PREGRASP_DIST), seed)
            if ok:
                pres.append((float(np.max(np.abs(q_pre - seed))), pitch, roll, flip, q_pre))
        plan = fallback = None
        for _, pitch, roll, flip, q_pre in sorted(pres, key=lambda c: c[0]):
            self._pitch, self._roll, self._flip = pitch, roll, flip
            q_grasp, ok = self._ik(*self._grasp_pose(0.0), q_pre)
            path = self._plan_path(q_grasp) if ok else None
            if path is None:
                continue
            candidate = (pitch, roll, flip, q_pre, q_grasp, path)
            fallback = fallback or candidate
            if not (self._collides(q_grasp) or self._sweep_collides(seed, q_pre)
                    or self._sweep_collides(q_pre, q_grasp, 3)):
                plan = candidate
                break
        plan = plan or fallback
        if plan is None:  # nothing fits: try a middle pitch, following the carried pose
            plan = (float(PITCHES[len(PITCHES) // 2]), False, False, seed, seed, None)
        self._pitch, self._roll, self._flip, self._q_pre, self._q_grasp, self._path = plan

    def _path_config(self, q_obj: float) -> np.ndarray:
        """The planned arm configuration at joint position ``q_obj`` (interpolated)."""
        if self._path is None:
            return self.env.data.qpos[self.env.scene.arm_qpos].copy()
        qs = np.array([p[0] for p in self._path])
        arms = np.array([p[1] for p in self._path])
        order = np.argsort(qs)
        return np.array([np.interp(q_obj, qs[order], arms[order, j]) for j in range(arms.shape[1])])
