"""What a task env shows: its observation space and dict (proprioception, the privileged
task state, the hand camera's frames), the camera's intrinsics and the scene render.

A mixin of ``base.ArmTaskEnv`` (which holds the scene, the data and the config these read),
kept apart so that the CMDP's dynamics, reward and cost read on their own in base.py.
"""

from __future__ import annotations

from collections import OrderedDict

import mujoco
import numpy as np
from gymnasium import spaces

from . import robot
from .camera import PartCamera, cheap_gl
from .objects import PART_CLASSES

OBS_VERSION = 2
"""The default observation content (1: qpos, gripper, tcp_pose and the 16-number task state;
2: also qvel, the servo targets' lead over qpos, and the target relative to the tool;
3: also the grasp depths, ``scene.grasp_depths``). A run's saved config records it, so that
a policy is always shown what it was trained on; the shipped state drawer reads version 3
(since 2026-12-25), the other shipped policies and the camera policies' teachers version 2."""
OBS_VERSIONS = (1, 2, 3)
TASK_STATE_DIM = {1: 16, 2: 19, 3: 21}
"""Length of the 'task' entry per observation version."""
OBS_MODES = ("proprio", "state", "rgbd")
DEPTH_FAR = 10.0  # depth beyond this (background) is clipped (m)
_RENDER_CACHE = 4  # GL renderers kept per env (each holds a context: ~100 ms to make)


class ObservationMixin:
    """Observation space, observations and renders of an ``ArmTaskEnv``."""

    _renderers: OrderedDict

    def _make_observation_space(self) -> spaces.Dict:
        lim = self.limits
        obs = {
            "qpos": spaces.Box(lim.lower.astype(np.float32), lim.upper.astype(np.float32), dtype=np.float32),
            "gripper": spaces.Box(0.0, 2 * robot.FINGER_TRAVEL + 0.01, shape=(1,), dtype=np.float32),
            "tcp_pose": spaces.Box(np.array([-3] * 3 + [-1] * 4, np.float32), np.array([3] * 3 + [1] * 4, np.float32),
                                   dtype=np.float32),
        }
        if self.obs_version >= 2:
            vmax = (2 * lim.max_velocity).astype(np.float32)  # bounds for the space; not clipped
            obs["qvel"] = spaces.Box(-vmax, vmax, dtype=np.float32)
            lead = np.float32(self.cfg.max_target_lead)
            obs["target_lead"] = spaces.Box(-lead, lead, shape=(7,), dtype=np.float32)
        if self.obs_mode == "state":
            obs["task"] = spaces.Box(-20.0, 20.0, shape=(TASK_STATE_DIM[self.obs_version],), dtype=np.float32)
        if self.obs_mode == "rgbd":
            h, w = self.cfg.image_height, self.cfg.image_width
            obs["rgb"] = spaces.Box(0, 255, shape=(h, w, 3), dtype=np.uint8)
            obs["depth"] = spaces.Box(0.0, DEPTH_FAR, shape=(h, w), dtype=np.float32)
            obs["seg"] = spaces.Box(0, len(PART_CLASSES) - 1, shape=(h, w), dtype=np.int16)
        return spaces.Dict(obs)

    def _observe(self) -> dict[str, np.ndarray]:
        obs = self._proprio(self.obs_version)
        if self.obs_mode == "state":
            obs["task"] = self.task_state(self.obs_version).astype(np.float32)
        if self.obs_mode == "rgbd":
            obs.update(self.render_hand_camera())
        return obs

    def state_observation(self, obs_version: int | None = None) -> dict[str, np.ndarray]:
        """The 'state' observation of the current state (at ``obs_version``, default the
        env's), whatever this env's obs_mode: what a privileged teacher policy reads beside a
        camera-observing student."""
        v = self.obs_version if obs_version is None else obs_version
        return dict(self._proprio(v), task=self.task_state(v).astype(np.float32))

    def _proprio(self, obs_version: int) -> dict[str, np.ndarray]:
        sc, d = self.scene, self.data
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, d.site_xmat[sc.tcp_site])
        quat = quat if quat[0] >= 0 else -quat  # one sign per rotation: same pose, same numbers
        obs = {
            "qpos": d.qpos[sc.arm_qpos].astype(np.float32),
            "gripper": np.array([d.qpos[sc.finger_qpos].sum()], dtype=np.float32),
            "tcp_pose": np.concatenate([d.site_xpos[sc.tcp_site], quat]).astype(np.float32),
        }
        if obs_version >= 2:
            # What the servos are doing: the energy is ||qdot||^2 and an action moves the
            # commanded joints, which lead qpos by up to max_target_lead (Eq. 33).
            obs["qvel"] = d.qvel[sc.arm_dof].astype(np.float32)
            obs["target_lead"] = (self._q_target - d.qpos[sc.arm_qpos]).astype(np.float32)
        return obs

    def task_state(self, obs_version: int | None = None) -> np.ndarray:
        """Privileged task state: target point (3), target part quat (4), joint axis (3),
        joint anchor (3), joint position q (1), progress (1), goal q (1) (16, obs version 1);
        from version 2, the target point relative to the tool centre point (3): the vector a
        reaching policy must drive to zero, given rather than left to be learned; from version
        3, the grasp depths at the episode's start (2: the handle's near surface and the face
        behind it along the approach axis, ``scene.grasp_depths``). Version 2's target point
        for a bar close to its face stands 4.5 cm off the face whatever the bar's standoff, so
        a state policy could not tell where the bar is along its approach (close bars are
        where the learned drawers fail: results/cpu-rlpd-wide-close/README.md)."""
        sc, d = self.scene, self.data
        quat = np.empty(4)
        if sc.grasp_site >= 0:
            mujoco.mju_mat2Quat(quat, d.site_xmat[sc.grasp_site])
        else:
            quat[:] = d.xquat[sc.moving_body]
        quat = quat if quat[0] >= 0 else -quat
        q = float(d.qpos[sc.obj_qpos])
        p = self.target_point()
        parts = [p, quat, d.xaxis[sc.obj_joint], d.xanchor[sc.obj_joint], [q, self._compute_progress(), self._q_goal]]
        v = self.obs_version if obs_version is None else obs_version
        if v >= 2:
            parts.append(p - d.site_xpos[sc.tcp_site])
        if v >= 3:
            parts.append(self.grasp_depths())
        return np.concatenate(parts)

    def grasp_depths(self) -> np.ndarray:
        """This episode's grasp depths (2,: ``scene.grasp_depths`` at reset), version 3's
        addition to the task state, without building the rest of it."""
        return self._grasp_depths

    def _cache_renderer(self, key, renderer) -> None:
        self._renderers[key] = renderer
        while len(self._renderers) > _RENDER_CACHE:
            self._renderers.popitem(last=False)[1].close()

    def render_hand_camera(self) -> dict[str, np.ndarray]:
        """The hand camera's rgb (H, W, 3) uint8, depth (H, W) float32 m, seg (H, W) int16."""
        key = (self.scene.obj.scene_key, "hand")
        cam = self._renderers.get(key)
        if cam is None:
            cam = PartCamera(self.scene.model, self.cfg.image_height, self.cfg.image_width, self.scene.geom_part,
                             other=len(PART_CLASSES) - 1)
            self._cache_renderer(key, cam)
        self._renderers.move_to_end(key)
        rgb, depth, seg = cam.render(self.data, self.scene.hand_camera)
        return {"rgb": rgb, "depth": np.clip(depth, 0.0, DEPTH_FAR), "seg": seg}

    def camera_intrinsics(self) -> np.ndarray:
        """Pinhole intrinsics K (3, 3) of the hand camera in pixels."""
        h, w = self.cfg.image_height, self.cfg.image_width
        f = (h / 2) / np.tan(np.radians(robot.CAMERA_FOVY) / 2)
        return np.array([[f, 0, w / 2], [0, f, h / 2], [0, 0, 1.0]])

    def render(self):
        if self.render_mode != "rgb_array" or self.scene is None:
            return None
        key = (self.scene.obj.scene_key, "scene")
        r = self._renderers.get(key)
        if r is None:
            r = cheap_gl(mujoco.Renderer(self.scene.model, self.cfg.render_height, self.cfg.render_width))
            self._cache_renderer(key, r)
        self._renderers.move_to_end(key)
        r.update_scene(self.data, camera=self.scene.scene_camera)
        return r.render().copy()

    def close(self):
        for r in self._renderers.values():
            r.close()
        self._renderers.clear()
