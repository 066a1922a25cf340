"""Shared machinery of the three tasks: the arm-and-object CMDP as a Gymnasium env.

Task contract (ManiSkill style): ``reset`` initialises an episode (object instance,
object pose, articulation, arm noise), ``_observe`` builds the observation dict,
``evaluate`` returns success and its flags, ``_reward_terms`` returns the named reward
terms (weights in ``TaskConfig.reward``) and the energy cost is its own channel in
``info["cost"]`` (OmniSafe's CMDP convention).

Reward terms (paper Eq. 34), each computed after the control step:
  r_reach = 1 - tanh(k * ||p_tcp - p_target||), p_target the grasp site of the target
            part (the handle, or the valve's rim/lever), k = ``reach_sharpness``.
  r_align = clip(delta clip(progress, 0, 1) / align_full_rate, -1, 1): the part moving
            towards its target during this step; motion past the target pays nothing.
  r_goal  = clip(progress, 0, 1), progress = (q - q_ref) / (q_target - q_ref).
  r_vis   = 1 if p_target projects inside the hand camera's image (in front of it), else 0.
  r_grasp = 0.5 * (number of finger pads touching the target part), in [0, 1].
and the success term that makes the reward agree with the success rule:
  r_success = on the step that succeeds (and ends the episode), 1 + the number of steps
            left before truncation; weight ``RewardScales.success`` (default: the sum of the
            five weights, the most a step can pay). Success is absorbing: the finished
            state is worth the best reward for the rest of the episode, so hovering short of
            the target, or moving on past it, earns less than succeeding, and succeeding
            sooner earns more (tests/test_reward.py pins the order with scripted policies).
Energy cost (paper Eq. 35): c_t = beta * mean over the substeps of ||qdot||^2 (7 arm joints).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium import spaces

from ..common.config import RewardScales, TaskConfig
from . import kinematics, robot
from .camera import PartCamera
from .objects import SPLIT_FAMILY, SPLITS, ArticulatedObject, draw_instance, make_object
from .observe import OBS_MODES, OBS_VERSION, OBS_VERSIONS, ObservationMixin
from .scene import Scene, compile_scene, grasp_depths

REWARD_VERSION = 2
"""The form of the reward (1: Eq. 34 as first built; 2: r_align on clipped progress and the
absorbing success term). Demonstrations record it; a run refuses ones made with another."""
CONTROL_MODES = ("joint_delta", "ee_delta")
_SCENE_CACHE = 32  # compiled scenes kept per env


class ArmTaskEnv(ObservationMixin, gym.Env):
    """Base class; subclasses set ``category`` and the per-task defaults."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}
    category: ClassVar[str] = ""
    default_reward: ClassVar[RewardScales] = RewardScales()
    # Energy scale beta of the cost, per task: chosen so that the noisy oracle demonstrations'
    # mean per-step cost is 0.07, above the paper's theta_0 = 0.06 and 1.56x its final 0.045
    # (the measurement is in results/calibration/beta.json; see README "Calibration").
    default_energy_beta: ClassVar[float] = 0.05
    # Per-episode object pose ranges: x of the object frame (m), y (m), yaw (rad).
    pose_x: ClassVar[tuple[float, float]] = (0.85, 0.95)
    pose_y: ClassVar[tuple[float, float]] = (-0.1, 0.1)
    pose_yaw: ClassVar[tuple[float, float]] = (-0.25, 0.25)

    def __init__(self, obs_mode: str = "state", control_mode: str = "joint_delta", split: str = "train",
                 config: TaskConfig | None = None, render_mode: str | None = None,
                 objects: list[ArticulatedObject] | None = None, instance_ids: list[int] | None = None,
                 obs_version: int = OBS_VERSION):
        if obs_mode not in OBS_MODES:
            raise ValueError(f"unknown obs_mode {obs_mode!r}; known: {OBS_MODES}")
        if control_mode not in CONTROL_MODES:
            raise ValueError(f"unknown control_mode {control_mode!r}; known: {CONTROL_MODES}")
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"unknown render_mode {render_mode!r}; known: None, 'rgb_array'")
        if split not in SPLITS:
            raise ValueError(f"unknown split {split!r}; known: {', '.join(SPLITS)}")
        if config is None:
            config = TaskConfig(reward=self.default_reward, energy_beta=self.default_energy_beta)
        if not isinstance(config, TaskConfig):
            raise ValueError(f"config must be a TaskConfig, got {type(config).__name__}")
        if obs_version not in OBS_VERSIONS:
            raise ValueError(f"unknown obs_version {obs_version!r}; known: {', '.join(map(str, OBS_VERSIONS))}")
        if objects is not None and not objects:
            raise ValueError("objects, when given, must be a non-empty list of ArticulatedObject")
        self.obs_mode, self.control_mode, self.split = obs_mode, control_mode, split
        self.obs_version = obs_version
        self.cfg, self.render_mode = config, render_mode
        self._objects = list(objects) if objects is not None else None
        self._instance_ids = list(instance_ids) if instance_ids is not None else None
        self.limits = robot.joint_limits()
        self._scenes: OrderedDict[str, tuple[Scene, mujoco.MjData, kinematics.ArmIK]] = OrderedDict()
        self._renderers: OrderedDict[tuple[str, str], PartCamera | mujoco.Renderer] = OrderedDict()
        self.scene: Scene | None = None
        self.data: mujoco.MjData | None = None
        self.ik: kinematics.ArmIK | None = None
        """The scene's IK (ee_delta steps; the oracle plans with it too)."""

        n_act = 8 if control_mode == "joint_delta" else 7
        self.action_space = spaces.Box(-1.0, 1.0, shape=(n_act,), dtype=np.float32)
        self.observation_space = self._make_observation_space()
        self._needs_reset = True

    # ------------------------------------------------------------------ episode
    def _select_object(self, options: dict) -> ArticulatedObject:
        if self._objects is not None:
            idx = int(options.get("object_index", self.np_random.integers(len(self._objects))))
            return self._objects[idx]
        family = SPLIT_FAMILY[self.split]
        if "instance_id" in options:
            return make_object(self.category, int(options["instance_id"]), family=family)
        if self._instance_ids is not None:
            return make_object(self.category, int(self._instance_ids[self.np_random.integers(len(self._instance_ids))]),
                               family=family)
        return make_object(self.category, draw_instance(self.split, self.np_random), family=family)

    def _load(self, obj: ArticulatedObject) -> None:
        if obj.scene_key in self._scenes:
            self._scenes.move_to_end(obj.scene_key)
        else:
            scene, cfg = compile_scene(obj, self.cfg), self.cfg
            ik = kinematics.ArmIK(scene.model, scene.tcp_site, scene.arm_qpos, scene.arm_dof, self.limits.lower,
                                  self.limits.upper, orientation_cost=cfg.ik_orientation_cost,
                                  posture_cost=cfg.ik_posture_cost, damping=cfg.ik_damping)
            self._scenes[obj.scene_key] = (scene, mujoco.MjData(scene.model), ik)
            while len(self._scenes) > _SCENE_CACHE:
                old, _ = self._scenes.popitem(last=False)
                for key in [k for k in self._renderers if k[0] == old]:
                    self._renderers.pop(key).close()
        self.scene, self.data, self.ik = self._scenes[obj.scene_key]

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        options = dict(options or {})
        obj = self._select_object(options)
        self._load(obj)
        sc, m, d, rng, cfg = self.scene, self.scene.model, self.data, self.np_random, self.cfg
        x, y = rng.uniform(*(cfg.pose_x or self.pose_x)), rng.uniform(*(cfg.pose_y or self.pose_y))
        yaw = rng.uniform(*(cfg.pose_yaw or self.pose_yaw))
        # The table placement, composed with the object's own root pose (a custom file's).
        place = np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])
        offset, own = np.asarray(obj.params.get("root_pos", (0.0, 0.0, 0.0))), obj.params.get("root_quat")
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, place)
        m.body_pos[sc.root_body] = np.array([x, y, 0.0]) + rot.reshape(3, 3) @ offset
        if own is None:
            m.body_quat[sc.root_body] = place
        else:
            mujoco.mju_mulQuat(m.body_quat[sc.root_body], place, np.asarray(own, dtype=np.float64))
        mujoco.mj_resetData(m, d)
        q_arm = robot.HOME_QPOS + rng.uniform(-cfg.arm_init_noise, cfg.arm_init_noise, size=7)
        d.qpos[sc.arm_qpos] = np.clip(q_arm, self.limits.lower, self.limits.upper)
        d.qpos[sc.finger_qpos] = robot.FINGER_TRAVEL
        q0 = rng.uniform(*obj.init_range)
        d.qpos[sc.obj_qpos] = q0
        self._q_target = d.qpos[sc.arm_qpos].copy()
        d.ctrl[sc.arm_act] = self._q_target
        d.ctrl[sc.gripper_act] = robot.FINGER_TRAVEL
        mujoco.mj_forward(m, d)
        self._q_ref = q0 if obj.relative_target else 0.0
        self._q_goal = q0 + obj.target if obj.relative_target else obj.target
        self._warnings = int(d.warning.number.sum())
        self._steps = 0
        self._progress = self._compute_progress()
        self._grasp_depths = np.array(grasp_depths(sc, d))  # rigid with the part: once per episode
        self._needs_reset = False
        self._last_obs = self._observe()
        return self._last_obs, {"object": obj.name, "pose": (float(x), float(y), float(yaw)), "q0": float(q0)}

    # ------------------------------------------------------------------ step
    def _check_action(self, action) -> np.ndarray:
        try:
            a = np.asarray(action, dtype=np.float64)
        except (TypeError, ValueError) as err:
            raise ValueError(f"action must be numeric, got {type(action).__name__}: {err}") from err
        if a.shape != self.action_space.shape:
            raise ValueError(f"action has shape {a.shape}; {self.control_mode} expects {self.action_space.shape}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action contains NaN or inf at index {np.flatnonzero(~np.isfinite(a)).tolist()}")
        return np.clip(a, -1.0, 1.0)

    def _arm_targets(self, a: np.ndarray) -> tuple[np.ndarray, float]:
        """Joint targets (7,) and the finger target (m) for a clipped action. Both modes move
        the *commanded* configuration (the servo targets), as Eq. 33 does: joint_delta by
        delta joint targets, ee_delta by a delta of the commanded tool pose (the targets' FK)."""
        sc, d, cfg = self.scene, self.data, self.cfg
        qpos = d.qpos[sc.arm_qpos]
        if self.control_mode == "joint_delta":
            target = self._q_target + cfg.max_joint_delta * a[:7]  # Eq. 33: delta target joint positions
            grip = a[7]
        else:
            target = self._q_target + self._ee_delta_dq(a[:3] * cfg.ee_max_pos_delta, a[3:6] * cfg.ee_max_rot_delta)
            grip = a[6]
        target = np.clip(target, qpos - cfg.max_target_lead, qpos + cfg.max_target_lead)
        target = np.clip(target, self.limits.lower, self.limits.upper)
        return target, robot.FINGER_TRAVEL * (1.0 - (grip + 1.0) / 2.0)  # -1 open, +1 closed

    def _ee_delta_dq(self, dpos: np.ndarray, drot: np.ndarray) -> np.ndarray:
        """The change of the joint targets that moves the commanded tool pose by (dpos, world
        frame; drot, a rotation vector): one IK QP at the targets, each joint moving at most
        ``max_joint_delta`` (joint_delta's cap), the wrist's redundancy pulled lightly
        towards the home posture."""
        commanded = self.data.qpos.copy()
        commanded[self.scene.arm_qpos] = self._q_target
        return self.ik.step_tool(commanded, dpos, drot, posture=robot.HOME_QPOS, max_step=self.cfg.max_joint_delta)

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (the episode ended or never started)")
        a = self._check_action(action)
        sc, m, d, cfg = self.scene, self.scene.model, self.data, self.cfg
        self._q_target, finger = self._arm_targets(a)
        d.ctrl[sc.arm_act] = self._q_target
        d.ctrl[sc.gripper_act] = finger
        sq_speed, work = 0.0, 0.0
        error = None
        for _ in range(cfg.substeps):
            mujoco.mj_step(m, d)
            qd = d.qvel[sc.arm_dof]
            sq_speed += float(qd @ qd)
            tau = d.qfrc_actuator[sc.arm_dof] + d.qfrc_gravcomp[sc.arm_dof]
            work += float(np.abs(tau * qd).sum()) * m.opt.timestep
        warnings = int(d.warning.number.sum())
        if warnings > self._warnings or not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            kinds = [mujoco.mjtWarning(i).name for i in np.flatnonzero(d.warning.number)]
            error = f"physics became unstable (MuJoCo warnings: {kinds or 'non-finite state'})"
        self._steps += 1
        truncated = self._steps >= cfg.max_steps
        if error is not None:
            self._needs_reset = True
            info = dict(physics_error=error, cost=0.0, energy=0.0, work=0.0, success=False)
            return self._last_obs, 0.0, False, True, info
        energy = sq_speed / cfg.substeps  # mean ||qdot||^2 over the substeps (Eq. 35 without beta)
        progress = self._compute_progress()
        terms = self._reward_terms(self._progress, progress)
        self._progress = progress
        ev = self.evaluate()
        terminated = bool(ev["success"] and cfg.terminate_on_success)
        terms["success"] = float(1 + cfg.max_steps - self._steps) if terminated else 0.0
        w = cfg.reward
        shaping = w.shaping
        reward = sum(shaping[k] * terms[k] for k in shaping) + w.success * terms["success"]
        self._needs_reset = terminated or truncated
        self._last_obs = self._observe()
        info = dict(cost=cfg.energy_beta * energy, energy=energy, work=work, reward_terms=terms,
                    elapsed_steps=self._steps, **ev)
        return self._last_obs, float(reward), terminated, truncated, info

    @property
    def joint_targets(self) -> np.ndarray:
        """Current PD targets (7,) of the arm joints."""
        return self._q_target.copy()

    @property
    def goal(self) -> tuple[float, float]:
        """(q_ref, q_goal) of the operated joint: progress = (q - q_ref) / (q_goal - q_ref)."""
        return self._q_ref, self._q_goal

    # ------------------------------------------------------------------ task quantities
    def _compute_progress(self) -> float:
        q = float(self.data.qpos[self.scene.obj_qpos])
        return (q - self._q_ref) / (self._q_goal - self._q_ref)

    def target_point(self) -> np.ndarray:
        """World position (3,) of the target part: its grasp site, else its geoms' centre."""
        sc, d = self.scene, self.data
        if sc.grasp_site >= 0:
            return d.site_xpos[sc.grasp_site].copy()
        return d.geom_xpos[sc.target_geoms].mean(axis=0)

    def _part_speeds(self) -> tuple[float, float]:
        """(linear speed of the target point, angular speed) of the moving part."""
        sc, d = self.scene, self.data
        qd = abs(float(d.qvel[sc.obj_dof]))
        if not sc.hinge:
            return qd, 0.0
        axis = d.xaxis[sc.obj_joint]
        r = self.target_point() - d.xanchor[sc.obj_joint]
        return qd * float(np.linalg.norm(r - np.dot(r, axis) * axis)), qd

    def evaluate(self) -> dict[str, Any]:
        """Success and the flags it is made of."""
        cfg, obj = self.cfg, self.scene.obj
        progress = self._compute_progress()
        if obj.relative_target:
            turned = progress > cfg.valve_success_fraction
            return dict(success=bool(turned), turned=bool(turned), progress=progress)
        lin, ang = self._part_speeds()
        opened = progress >= cfg.success_fraction
        static = lin < cfg.static_lin_vel and ang < cfg.static_ang_vel
        return dict(success=bool(opened and static), opened=bool(opened), static=bool(static), progress=progress)

    def _reward_terms(self, prev_progress: float, progress: float) -> dict[str, float]:
        """The five Eq. 34 terms of a step that took progress from ``prev_progress``."""
        sc, d, cfg = self.scene, self.data, self.cfg
        p = self.target_point()
        dist = float(np.linalg.norm(d.site_xpos[sc.tcp_site] - p))
        gained = float(np.clip(progress, 0.0, 1.0) - np.clip(prev_progress, 0.0, 1.0))  # nothing past the target
        return dict(reach=1.0 - float(np.tanh(cfg.reach_sharpness * dist)),
                    align=float(np.clip(gained / cfg.align_full_rate, -1.0, 1.0)),
                    goal=float(np.clip(progress, 0.0, 1.0)),
                    vis=float(self._in_view(p)),
                    grasp=0.5 * self.pads_touching())

    def _in_view(self, p: np.ndarray) -> bool:
        sc, d, cfg = self.scene, self.data, self.cfg
        pc = d.cam_xmat[sc.hand_camera].reshape(3, 3).T @ (p - d.cam_xpos[sc.hand_camera])
        depth = -pc[2]  # cameras look along their -z
        if depth <= 0:
            return False
        tan_v = np.tan(np.radians(sc.model.cam_fovy[sc.hand_camera]) / 2)
        tan_h = tan_v * cfg.image_width / cfg.image_height
        return abs(pc[0]) / depth < tan_h and abs(pc[1]) / depth < tan_v

    def pads_touching(self) -> int:
        """How many finger pads (0-2) touch the target part now."""
        sc, d = self.scene, self.data
        if d.ncon == 0:
            return 0
        g = d.contact.geom[: d.ncon]
        hits = 0
        for pad in sc.pad_geoms:
            other = np.where(g[:, 0] == pad, g[:, 1], np.where(g[:, 1] == pad, g[:, 0], -1))
            hits += int(np.isin(other[other >= 0], sc.target_geoms).any())
        return hits
