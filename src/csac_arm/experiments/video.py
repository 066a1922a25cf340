"""Video frames of a rollout: the third-person view beside the hand camera."""

from __future__ import annotations

import numpy as np

from ..common.io import write_video

PART_COLOURS = np.array([[255, 40, 40], [40, 200, 255], [255, 220, 0], [160, 255, 120], [255, 0, 255], [255, 255, 255]],
                        np.uint8)
"""Colour of each part class (``PART_CLASSES`` order) where a sampled point is drawn."""


def draw_sample(base, hand: np.ndarray, points: np.ndarray, parts: np.ndarray) -> np.ndarray:
    """The hand-camera image with world points (M, 3) of part classes (M,) drawn on it as
    small squares (the policy's sampled part points, as the camera sees them)."""
    from ..perception.lifting import OPTICAL_TO_MUJOCO

    img = hand.copy()
    d, sc = base.data, base.scene
    cam = (points - d.cam_xpos[sc.hand_camera]) @ d.cam_xmat[sc.hand_camera].reshape(3, 3) @ OPTICAL_TO_MUJOCO
    front = cam[:, 2] > 1e-3
    uvw = cam[front] @ base.camera_intrinsics().T
    uv = np.floor(uvw[:, :2] / uvw[:, 2:3]).astype(int)
    h, w = img.shape[:2]
    for (u, v), c in zip(uv, parts[front]):
        if 0 <= u < w and 0 <= v < h:
            img[max(v - 1, 0):v + 2, max(u - 1, 0):u + 2] = PART_COLOURS[c]
    return img


def video_frame(env, obs) -> np.ndarray:
    """Third-person view beside the hand camera, one uint8 frame (the hand camera alone
    when the env does not render); a point-cloud policy's sampled part points are drawn on
    the hand camera's view."""
    base = env.unwrapped
    scene = base.render() if base.render_mode == "rgb_array" else None
    hand = obs["rgb"] if "rgb" in obs else base.render_hand_camera()["rgb"]
    sample = getattr(env, "last_sample", None)
    if sample is not None:
        hand = draw_sample(base, hand, *sample)
    if scene is None:
        return hand
    h = scene.shape[0]
    pad = np.zeros((h, hand.shape[1], 3), np.uint8)
    top = (h - hand.shape[0]) // 2
    pad[top:top + hand.shape[0]] = hand
    return np.concatenate([scene, pad], axis=1)


class VideoRecorder:
    """Collects the frames of the first ``episodes`` episodes (an ``on_step(k, obs)`` hook
    of ``rl.rollout.evaluate``) and writes them as one video."""

    def __init__(self, env, episodes: int = 2):
        self.env, self.episodes, self.frames = env, episodes, []

    def __call__(self, k: int, obs) -> None:
        if k < self.episodes:
            self.frames.append(video_frame(self.env, obs))

    def write(self, path) -> None:
        write_video(path, self.frames, fps=self.env.metadata["render_fps"])
