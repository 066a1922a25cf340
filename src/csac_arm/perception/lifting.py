"""Lifting (paper Eqs. 3-5): depth pixels of a part to 3D points, in the tool frame.

Pinhole model with pixel centres at (u + 0.5, v + 0.5): p = D(u, v) K^-1 [u, v, 1] in the
optical frame (x right, y down, z forward). MuJoCo cameras look along their -z with y
up, so the optical frame is the camera frame with y and z negated. The camera pose
comes from the simulator (``cam_xpos``, ``cam_xmat``), the tool pose from the TCP site.
"""

from __future__ import annotations

import numpy as np

OPTICAL_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])


def pixel_rays(intrinsics: np.ndarray, height: int, width: int) -> np.ndarray:
    """Rays K^-1 [u + 0.5, v + 0.5, 1] for every pixel: (H, W, 3), optical frame."""
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    pix = np.stack([u + 0.5, v + 0.5, np.ones_like(u)], axis=-1)
    return pix @ np.linalg.inv(intrinsics).T


def lift(depth: np.ndarray, intrinsics: np.ndarray, rays: np.ndarray | None = None) -> np.ndarray:
    """depth: (H, W) metres (z along the optical axis) -> points (H, W, 3) in the MuJoCo
    camera frame (x right, y up, looking along -z)."""
    if depth.ndim != 2:
        raise ValueError(f"depth must be (H, W), got shape {depth.shape}")
    if rays is None:
        rays = pixel_rays(intrinsics, *depth.shape)
    if rays.shape[:2] != depth.shape:
        raise ValueError(f"depth frame {depth.shape} does not match the camera's {rays.shape[:2]}")
    return (depth[..., None] * rays) @ OPTICAL_TO_MUJOCO


def to_world(points: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """Points (..., 3) in a frame with world pose (pos (3,), rot (3, 3)) -> world frame."""
    return points @ rot.T + pos


def from_world(points: np.ndarray, pos: np.ndarray, rot: np.ndarray) -> np.ndarray:
    """World points (..., 3) -> the frame with world pose (pos, rot)."""
    return (points - pos) @ rot


class FrameLifter:
    """Lifting (Eqs. 3-5) and the two frame changes a camera observation needs, fused:
    ``__call__(depth, cam_pos, cam_rot, tcp_pos, tcp_rot)`` -> (world, tool) points, each
    (H, W, 3), the same values as ``to_world(lift(...))`` and ``from_world`` of that to
    rounding. Each frame is one 3 x 3 by 3 x (H W) product on the pixel rays kept planar
    (3, H W), scaled by the depth and offset row by row: NumPy's (H W, 3) @ (3, 3) plus a
    (3,) offset runs its inner loops over the short axis of 3, four times slower on the
    camera's 36,864 pixels. The outputs are views of planar (3, H, W) arrays."""

    def __init__(self, intrinsics: np.ndarray, height: int, width: int):
        self.shape = (height, width)
        self.rays = np.ascontiguousarray(pixel_rays(intrinsics, height, width).reshape(-1, 3).T)  # (3, H W)

    def _frame(self, m: np.ndarray, offset: np.ndarray, depth: np.ndarray) -> np.ndarray:
        out = m @ self.rays  # (3, H W): the rays in the frame
        out *= depth
        out += offset[:, None]
        return out.reshape(3, *self.shape).transpose(1, 2, 0)

    def __call__(self, depth: np.ndarray, cam_pos: np.ndarray, cam_rot: np.ndarray, tcp_pos: np.ndarray,
                 tcp_rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        if depth.shape != self.shape:
            raise ValueError(f"depth frame has shape {depth.shape}; the camera gives {self.shape}")
        d = depth.reshape(-1).astype(np.float64)
        to_world_m = cam_rot @ OPTICAL_TO_MUJOCO  # optical ray -> world direction
        to_tool_m = tcp_rot.T @ to_world_m
        world = self._frame(to_world_m, cam_pos, d)
        tool = self._frame(to_tool_m, tcp_rot.T @ (cam_pos - tcp_pos), d)
        return world, tool
