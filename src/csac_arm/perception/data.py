"""Synthetic segmentation data from the task scenes (paper Section 3.2).

Each sample: an object instance on the table with a random pose and articulation,
the arm placed by IK so that the hand camera looks at the object from a random
viewpoint and distance, random light and part colours, then the hand camera's RGB,
depth and ground-truth part labels.

Splits: ``train`` draws objects from the RL training instances plus fresh instances
of the 'sample' range (never the held-out ids), ``val`` from the held-out test ids.
Samples are grouped by object (one scene compile per group) and written in shards of
``shard_size``; a shard is a pure function of (split, shard index, seed), so an
interrupted run re-run with the same arguments continues with the missing shards.
"""

from __future__ import annotations

import io
import json
import zlib
from pathlib import Path

import mujoco
import numpy as np
from tqdm import tqdm

from ..common.io import atomic_write_bytes
from ..envs import kinematics, make_env, robot
from ..envs.objects import CATEGORIES, SAMPLE_MIN_ID, TEST_IDS, TRAIN_IDS

TASK_OF = {"door": "open-door", "drawer": "open-drawer", "valve": "turn-valve"}
PER_OBJECT = 10  # consecutive samples that share one object instance
EXTRA_TRAIN_OBJECTS = 60  # sampled instances per category added to the training split


def _object_ids(split: str, category: str) -> list[int]:
    if split == "train":
        extra = np.random.default_rng(zlib.crc32(f"seg-train-{category}".encode())).integers(
            SAMPLE_MIN_ID, 2**31 - 1, size=EXTRA_TRAIN_OBJECTS)
        return list(TRAIN_IDS) + [int(i) for i in extra]
    if split == "val":
        return list(TEST_IDS)
    raise ValueError(f"unknown data split {split!r}; known: train, val")


def _random_colour(rng):
    return [*rng.uniform(0.05, 0.95, size=3), 1.0]


class SceneSampler:
    """Renders randomised frames of the task scenes."""

    def __init__(self):
        self.envs = {c: make_env(TASK_OF[c], obs_mode="proprio") for c in CATEGORIES}

    def sample(self, category: str, instance_id: int, rng: np.random.Generator) -> dict[str, np.ndarray]:
        env = self.envs[category]
        env.reset(seed=int(rng.integers(2**31)), options={"instance_id": instance_id})
        sc, m, d = env.scene, env.scene.model, env.data
        q_ref, q_goal = env.goal
        d.qpos[sc.obj_qpos] = q_ref + rng.uniform(-0.05, 1.1) * (q_goal - q_ref)
        if not sc.obj.relative_target:
            lo, hi = m.jnt_range[sc.obj_joint]
            d.qpos[sc.obj_qpos] = np.clip(d.qpos[sc.obj_qpos], lo, hi)
        d.qpos[sc.finger_qpos] = rng.uniform(0, robot.FINGER_TRAVEL)
        mujoco.mj_kinematics(m, d)
        self._place_camera(env, rng)
        self._randomise_look(env, rng)
        mujoco.mj_forward(m, d)
        frame = env.render_hand_camera()
        return {"rgb": frame["rgb"], "depth": frame["depth"].astype(np.float16), "seg": frame["seg"].astype(np.uint8)}

    @staticmethod
    def _place_camera(env, rng) -> None:
        """IK for a tool pose looking at a point of the object from a random direction."""
        sc, m, d = env.scene, env.scene.model, env.data
        focus = d.site_xpos[sc.grasp_site] + rng.uniform(-0.1, 0.1, size=3) * [0.5, 1.0, 1.0]
        yaw, pitch = rng.uniform(-0.6, 0.6), rng.uniform(0.0, 0.75)
        root_yaw = 2 * np.arctan2(m.body_quat[sc.root_body][3], m.body_quat[sc.root_body][0])
        yaw += root_yaw
        approach = np.array([np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), -np.sin(pitch)])
        dist = rng.uniform(0.08, 0.45)
        side = np.cross([0.0, 0.0, 1.0], approach)
        roll = rng.uniform(-0.6, 0.6)
        finger = np.cos(roll) * side + np.sin(roll) * np.cross(approach, side)
        rot = kinematics.tool_rotation(approach, finger)
        seed = robot.HOME_QPOS + rng.uniform(-0.2, 0.2, size=7)
        d.qpos[sc.arm_qpos] = seed
        d.qpos[sc.arm_qpos], _, _ = env.ik.solve(d.qpos, focus - dist * approach, rot, posture=seed, iters=60)

    @staticmethod
    def _randomise_look(env, rng) -> None:
        sc, m = env.scene, env.scene.model
        colours = {part: _random_colour(rng) for part in range(6)}
        obj_geoms = np.flatnonzero(m.geom_bodyid >= sc.root_body)
        for g in obj_geoms:  # one colour per part class, jittered per geom
            jitter = rng.uniform(-0.06, 0.06, size=3)
            m.geom_rgba[g, :3] = np.clip(np.array(colours[int(sc.geom_part[g])][:3]) + jitter, 0, 1)
        table = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "table")
        m.geom_rgba[table, :3] = rng.uniform(0.2, 0.8, size=3)
        m.light_diffuse[:] = rng.uniform(0.2, 0.8, size=(m.nlight, 1)) * np.ones(3)
        m.light_pos[:, :2] += rng.uniform(-0.02, 0.02, size=(m.nlight, 2))
        m.light_pos[:, :2] = np.clip(m.light_pos[:, :2], -1.0, 1.0)


def shard_path(out: Path, split: str, index: int) -> Path:
    return out / split / f"shard_{index:04d}.npz"


def make_data(out: str | Path, split: str, samples: int, shard_size: int = 200, seed: int = 0,
              progress: bool = True) -> list[Path]:
    """Write ``samples`` frames of ``split`` into shards under ``out/split``; skip shards
    that exist (resume). Returns the shard paths."""
    out = Path(out)
    if samples <= 0 or shard_size <= 0 or shard_size % PER_OBJECT:
        raise ValueError(f"need samples > 0 and shard_size a positive multiple of {PER_OBJECT}")
    n_shards = -(-samples // shard_size)
    paths = [shard_path(out, split, i) for i in range(n_shards)]
    todo = [i for i, p in enumerate(paths) if not p.exists()]
    sampler = SceneSampler() if todo else None
    ids = {c: _object_ids(split, c) for c in CATEGORIES}
    bar = tqdm(total=samples, desc=f"make-data {split}", unit="frame", disable=not progress,
               initial=sum(min(shard_size, samples - i * shard_size) for i in range(n_shards) if i not in todo))
    for i in todo:
        count = min(shard_size, samples - i * shard_size)
        frames = {"rgb": [], "depth": [], "seg": []}
        meta = []
        for j in range(count):
            k = i * shard_size + j
            group = k // PER_OBJECT
            category = CATEGORIES[group % len(CATEGORIES)]
            pool = ids[category]
            instance = pool[np.random.default_rng([seed, zlib.crc32(split.encode()), group]).integers(len(pool))]
            rng = np.random.default_rng([seed, zlib.crc32(split.encode()), k, 1])
            frame = sampler.sample(category, instance, rng)
            for key in frames:
                frames[key].append(frame[key])
            meta.append({"category": category, "instance": int(instance)})
            bar.update(1)
        buf = io.BytesIO()
        np.savez_compressed(buf, **{k: np.stack(v) for k, v in frames.items()}, meta=json.dumps(meta))
        atomic_write_bytes(paths[i], buf.getvalue())
    bar.close()
    return paths


def load_shards(folder: str | Path) -> dict[str, np.ndarray]:
    """All shards of a split folder, concatenated: rgb (N, H, W, 3) uint8, depth (N, H, W)
    float16, seg (N, H, W) uint8."""
    files = sorted(Path(folder).glob("shard_*.npz"))
    if not files:
        raise FileNotFoundError(f"no shards in {folder}: make them with `csac-arm perception make-data`")
    parts = {"rgb": [], "depth": [], "seg": []}
    for f in files:
        try:
            with np.load(f) as z:
                for k in parts:
                    parts[k].append(z[k])
        except Exception as err:
            raise ValueError(f"shard {f} is unreadable ({err}); delete it and re-run make-data") from err
    return {k: np.concatenate(v) for k, v in parts.items()}
