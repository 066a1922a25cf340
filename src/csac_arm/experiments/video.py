"""Video frames of a rollout: the third-person view beside the hand camera."""

from __future__ import annotations

import numpy as np

from ..common.io import write_video


def video_frame(env, obs) -> np.ndarray:
    """Third-person view beside the hand camera, one uint8 frame (the hand camera alone
    when the env does not render)."""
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
