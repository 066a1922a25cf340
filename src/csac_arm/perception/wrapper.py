"""The observation pipeline: rgbd frame -> part labels (+ uncertainty) -> lifted part
points -> frame-consistent weighted samples in the tool frame (+ optional frozen
PointNet feature), beside proprioception. Algorithm 1's perception lines."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from gymnasium import spaces

from ..envs.base import ArmTaskEnv
from ..envs.objects import PART_CLASSES
from ..envs.observe import DEPTH_FAR
from .lifting import FrameLifter, to_world
from .perturb import CameraPerturbation
from .sampling import PartPointSampler, SamplerConfig
from .uncertainty import UncertainSegmenter

SEG_SOURCES = ("gt", "learned")
POINT_RANGE = 5.0  # metres: bound of the points' coordinates in the observation space


PROPRIO = ("qpos", "gripper", "tcp_pose", "qvel", "target_lead")
"""The env's observation entries a real robot has (the rest is the simulator's state)."""
MAX_ALIKE = 3
"""Most alike movable parts of one object a command distinguishes (the generator's drawers)."""


def target_command(obj) -> np.ndarray:
    """The operator's command (2 * MAX_ALIKE,): one-hot of the target's index among the
    object's alike parts counted from the bottom, then one-hot of their count. A drawer
    cabinet says which drawer; a door, a valve or a custom object is 1 of 1."""
    k, n = int(obj.params.get("target_index", 0)), int(obj.params.get("n_drawers", 1))
    if not 0 <= k < n <= MAX_ALIKE:
        raise ValueError(f"object {obj.name}: target {k} of {n} alike parts; a command names one of at most {MAX_ALIKE}")
    out = np.zeros(2 * MAX_ALIKE, np.float32)
    out[k], out[MAX_ALIKE + n - 1] = 1.0, 1.0
    return out


class PartPointCloudWrapper(gym.ObservationWrapper):
    """Wraps a task env made with ``obs_mode='rgbd'``.

    Observation: ``points`` (P * N_s, 3 + C) float32 (xyz in the tool frame, one-hot part),
    ``part_present`` (P,), and the env's proprioception (``PROPRIO``: ``qpos``, ``gripper``,
    ``tcp_pose`` and, at obs version 2, ``qvel`` and ``target_lead``); with an
    ``encoder`` (a frozen PointNet), ``feature`` (128,) instead of the points.
    ``seg_source``: 'gt' uses the simulator's masks (zero uncertainty); 'learned' runs the
    segmenter with K-pass uncertainty. ``command``: also ``command`` (``target_command``),
    which drawer the operator asks for. ``segmenter_weights``: the learned segmenter's file
    (``loading.segmenter_path``; '' the shipped one) when no ``segmenter`` is given.
    """

    def __init__(self, env: gym.Env, seg_source: str = "gt", sampler: SamplerConfig = SamplerConfig(),
                 segmenter: UncertainSegmenter | None = None, encoder: torch.nn.Module | None = None,
                 seed: int = 0, perturb: CameraPerturbation = CameraPerturbation(), command: bool = False,
                 segmenter_weights: str = ""):
        super().__init__(env)
        base = env.unwrapped
        if not isinstance(base, ArmTaskEnv) or base.obs_mode != "rgbd":
            raise ValueError("PartPointCloudWrapper needs a csac_arm task env made with obs_mode='rgbd'")
        if seg_source not in SEG_SOURCES:
            raise ValueError(f"unknown seg_source {seg_source!r}; known: {SEG_SOURCES}")
        if seg_source == "learned" and segmenter is None:
            from .loading import load_segmenter

            # float32: bfloat16 autocast keeps the held-out IoU (results/perception-bf16) but
            # does not pay at these sizes (17.7 against 17.0 ms per frame, BENCHMARKS.md)
            segmenter = UncertainSegmenter(load_segmenter(segmenter_weights), seed=seed)
        if seg_source == "gt" and perturb.colour_shift:
            raise ValueError("colour_shift changes the RGB frames, which true masks ('points-gt') never read; "
                             "use it with the learned segmenter ('points')")
        self.seg_source, self.segmenter, self.encoder, self.command = seg_source, segmenter, encoder, command
        self.sampler = PartPointSampler(sampler, seed=seed)
        self._seed = seed
        self.perturb = perturb
        self._noise = np.random.default_rng(seed)
        self._colour = perturb.episode(self._noise)
        self.last_sample: tuple[np.ndarray, np.ndarray] | None = None
        """The last observation's sampled points (M, 3) in the world frame and their classes."""
        self._lift = FrameLifter(base.camera_intrinsics(), base.cfg.image_height, base.cfg.image_width)
        n_pts, dim = self.sampler.out_shape
        keep = {k: v for k, v in env.observation_space.spaces.items() if k in PROPRIO}
        extra = {"part_present": spaces.Box(0.0, 1.0, shape=(len(sampler.parts),), dtype=np.float32)}
        if command:
            extra["command"] = spaces.Box(0.0, 1.0, shape=(2 * MAX_ALIKE,), dtype=np.float32)
        if encoder is None:
            extra["points"] = spaces.Box(-POINT_RANGE, POINT_RANGE, shape=(n_pts, dim), dtype=np.float32)
        else:
            encoder.eval()
            extra["feature"] = spaces.Box(-np.inf, np.inf, shape=(encoder.feature_dim,), dtype=np.float32)
        self.observation_space = spaces.Dict({**keep, **extra})

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        obs, info = self.env.reset(seed=seed, options=options)
        # The queues start empty each episode; the sampler's stream follows the episode seed.
        self.sampler.reset(self._seed if seed is None else seed)
        if seed is not None:  # the camera's noise and the segmenter's passes follow the episode seed
            self._noise = np.random.default_rng([seed, 1])  # (an unseeded reset continues them)
            if self.segmenter is not None:
                self.segmenter.reseed(seed)
        self._colour = self.perturb.episode(self._noise)
        return self.observation(obs), info

    def part_frame(self, obs: dict) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """What the sampler reads of one camera frame: the lifted pixels in the tool frame and
        in the world frame (H, W, 3 each), their part labels (background where the depth is
        at the far plane) and their uncertainty (H, W; zero for true masks)."""
        base = self.env.unwrapped
        depth = obs["depth"]
        if depth.shape != self._lift.shape:
            raise ValueError(f"depth frame has shape {depth.shape}; the camera gives {self._lift.shape}")
        depth = self.perturb.depth(depth, DEPTH_FAR, self._noise)
        if self.seg_source == "gt":
            labels, unc = obs["seg"], np.zeros(depth.shape)
        else:
            labels, unc, _ = self.segmenter(self.perturb.rgb(obs["rgb"], *self._colour), depth)
        labels = self.perturb.labels(labels, len(PART_CLASSES) - 1)
        d, sc = base.data, base.scene
        # the queue lives in the world frame (the hand moves), the policy reads the tool frame
        world, tool = self._lift(depth, d.cam_xpos[sc.hand_camera], d.cam_xmat[sc.hand_camera].reshape(3, 3),
                                 d.site_xpos[sc.tcp_site], d.site_xmat[sc.tcp_site].reshape(3, 3))
        labels = np.where(depth >= DEPTH_FAR, len(PART_CLASSES) - 1, labels)  # background never counts as a part
        return tool, world, labels, unc

    def part_points(self, obs: dict) -> tuple[np.ndarray, np.ndarray]:
        """Sampled part points (P * N_s, 3 + C) in the tool frame and the presence flags (P,)."""
        tool, world, labels, unc = self.part_frame(obs)
        d, sc = self.env.unwrapped.data, self.env.unwrapped.scene
        feats, present = self.sampler.sample(tool, labels, unc, consistency_points=world)
        np.clip(feats[:, :3], -POINT_RANGE, POINT_RANGE, out=feats[:, :3])
        # The sample in the world frame, for drawing it on the camera image (videos, demo).
        keep = np.repeat(present > 0.5, self.sampler.cfg.n_points)
        tcp_pos, tcp_rot = d.site_xpos[sc.tcp_site], d.site_xmat[sc.tcp_site].reshape(3, 3)
        self.last_sample = (to_world(feats[keep, :3], tcp_pos, tcp_rot), feats[keep, 3:].argmax(axis=1))
        return feats, present

    def observation(self, obs: dict) -> dict:
        feats, present = self.part_points(obs)
        out = {k: obs[k] for k in PROPRIO if k in obs}
        out["part_present"] = present
        if self.command:
            out["command"] = target_command(self.env.unwrapped.scene.obj)
        if self.encoder is None:
            out["points"] = feats
        else:
            with torch.inference_mode():
                mask = np.repeat(present, self.sampler.cfg.n_points)
                g = self.encoder(torch.from_numpy(feats)[None], torch.from_numpy(mask)[None])
            out["feature"] = g[0].numpy().astype(np.float32)
        return out
