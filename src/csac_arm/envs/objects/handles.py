"""Handles shared by doors and drawers: bar, knob and U-shaped, on a front face."""

from __future__ import annotations

import mujoco
import numpy as np

from .base import PartBuilder

HANDLE_TYPES = ("bar", "knob", "u")
STANDOFF = 0.06  # distance (m) of the grasped section in front of the face: clears the pads


def frame_quat(x_axis: np.ndarray, z_axis: np.ndarray) -> list[float]:
    """Quaternion of the frame with the given x and z axes (orthonormal)."""
    mat = np.column_stack([x_axis, np.cross(z_axis, x_axis), z_axis])
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, mat.reshape(-1))
    return list(quat)


def add_handle(b: PartBuilder, body: mujoco.MjsBody, kind: str, face_x: float, y: float,
               z: float, vertical: bool, rng: np.random.Generator, rgba, site: bool = True) -> dict:
    """Add a handle on the face x = ``face_x`` (front towards -x) centred at (y, z),
    and the ``grasp`` site on ``body``. Returns the handle's parameters."""
    axis = np.array([0.0, 0.0, 1.0]) if vertical else np.array([0.0, 1.0, 0.0])
    x_grip = face_x - STANDOFF
    centre = np.array([x_grip, y, z])
    if kind == "knob":
        radius = float(rng.uniform(0.018, 0.026))
        b.geom(body, "handle", "cylinder", [0.008], rgba=rgba,
               fromto=[face_x, y, z, x_grip + 0.01, y, z])
        b.geom(body, "handle", "cylinder", [radius, 0.012], pos=centre, rgba=rgba,
               quat=frame_quat(np.array([0.0, 1.0, 0.0]), np.array([1.0, 0.0, 0.0])))
        params = dict(radius=radius, length=0.024)
    else:
        half = float(rng.uniform(0.06, 0.10))
        radius = float(rng.uniform(0.009, 0.013) if kind == "bar" else rng.uniform(0.011, 0.015))
        ends = [centre - 0.85 * half * axis, centre + 0.85 * half * axis]
        post_kind, post_r = ("cylinder", 0.007) if kind == "bar" else ("capsule", radius)
        for end in ends:
            b.geom(body, "handle", post_kind, [post_r], rgba=rgba,
                   fromto=[face_x, *end[1:], *end])
        shape = "cylinder" if kind == "bar" else "capsule"
        b.geom(body, "handle", shape, [radius], rgba=rgba,
               fromto=[*(centre - half * axis), *(centre + half * axis)])
        params = dict(radius=radius, length=2 * half)
    finger = np.array([0.0, 1.0, 0.0]) if vertical else np.array([0.0, 0.0, 1.0])
    if site:
        body.add_site(name="grasp", pos=list(centre), quat=frame_quat(finger, np.array([1.0, 0.0, 0.0])),
                      size=[0.01, 0, 0], rgba=[0, 1, 0, 0.5], group=4)
    return dict(handle_type=kind, handle_vertical=vertical, handle_pos=centre.tolist(), **params)
