"""What every articulated object is: an MjSpec with one root body, a map from geom
names to part classes, the joint to operate and its target.

Object frame convention (generated objects): origin on the table at the front-bottom
centre of the object, +x pointing away from the robot (the object's front faces -x),
+z up. The scene places the root body on the table with a per-episode pose.
"""

from __future__ import annotations

import zlib
from dataclasses import dataclass, field

import mujoco
import numpy as np

from ..robot import WORLD_CONAFFINITY, WORLD_CONTYPE

PART_CLASSES = ("handle", "door", "cabinet", "fixlink", "switchlink", "other")
"""Segmentation classes, in the order of the paper's Table 7. ``other`` is everything
else: the robot, the table, the floor and the background."""
PART_ID = {name: i for i, name in enumerate(PART_CLASSES)}
CATEGORIES = ("door", "drawer", "valve")
HINGE, SLIDE = mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE
LIMITED = mujoco.mjtLimited.mjLIMITED_TRUE


@dataclass
class ArticulatedObject:
    """An object ready to be attached to a scene."""

    name: str
    """Unique name, e.g. 'door-3' or 'custom:my_cabinet'."""
    category: str
    """'door', 'drawer', 'valve' or 'custom'."""
    spec: mujoco.MjSpec
    """The object; its worldbody holds exactly one body, the root (fixed to the table)."""
    joint: str
    """Name (in ``spec``) of the hinge or slide joint the task operates."""
    target: float
    """Target of the operated joint: absolute (rad or m, doors and drawers) or a turn
    added to the initial angle (valves), see ``relative_target``."""
    relative_target: bool
    """False: success is q >= success_fraction * target with the part static (open rule).
    True: success is (q - q0) / target > valve_success_fraction (turn rule)."""
    init_range: tuple[float, float]
    """Initial joint position is drawn uniformly from this range at reset."""
    parts: dict[str, str]
    """Geom name (in ``spec``) -> part class; unlisted geoms are 'other'."""
    grasp_site: str | None = None
    """Site on the moving part: its position is the reach target; its z axis is the
    approach direction into the part and its x axis the fingers' closing axis."""
    params: dict = field(default_factory=dict)
    """The generator's parameters (sizes, handle type, damping...), for inspection."""
    part: str | None = None
    """The part class that the reach and grasp terms refer to; None: 'switchlink' for a
    valve or a turn (relative_target), else 'handle'."""
    uid: str = ""
    """What tells apart objects of one name (a custom object's description digest): the
    env keeps one compiled scene per ``scene_key``."""

    @property
    def target_part(self) -> str:
        """The part class that the reach and grasp terms refer to."""
        if self.part is not None:
            return self.part
        return "switchlink" if self.category == "valve" or self.relative_target else "handle"

    @property
    def scene_key(self) -> str:
        """The key of this object's compiled scene (name and uid)."""
        return f"{self.name}#{self.uid}" if self.uid else self.name


def instance_rng(category: str, instance_id: int) -> np.random.Generator:
    """The generator of one object: a pure function of (category, instance id)."""
    if instance_id < 0:
        raise ValueError(f"instance id must be >= 0, got {instance_id}")
    return np.random.default_rng([zlib.crc32(category.encode()), int(instance_id)])


FAMILIES = ("base", "wide", "wider", "wide-close", "wider-low")
"""The generator's range families: the base ranges, the wide ones (``WIDE_DOORS``...), the
wide ones plus fronts the wide family lacks (bars without posts, square bars, bare drawer
panels) and the wide ones with half the handles close to their face (``handles.range_families``);
'wider-low' the wider ones with more handles low over the table (doors only; ADROIT's door).
Each has a stream of its own, so that adding one changes no other."""


def object_stream(category: str, instance_id: int, family: str) -> tuple[str, np.random.Generator]:
    """The name and generator of one object: the base stream ``<category>-<id>``, or for
    another family a stream of its own, ``<category>-<family>-<id>``."""
    if family not in FAMILIES:
        raise ValueError(f"unknown object family {family!r}; known: {FAMILIES}")
    stream = category if family == "base" else f"{category}-{family}"
    return f"{stream}-{instance_id}", instance_rng(stream, instance_id)


class PartBuilder:
    """Adds named geoms to bodies of an object spec and records their part class."""

    def __init__(self, name: str):
        self.spec = mujoco.MjSpec()
        self.spec.modelname = name
        self.spec.compiler.degree = False
        self.parts: dict[str, str] = {}
        self._count: dict[str, int] = {}

    def geom(self, body: mujoco.MjsBody, part: str, kind: str, size, pos=(0, 0, 0),
             rgba=(0.6, 0.6, 0.6, 1.0), fromto=None, quat=None, **kw) -> str:
        """Add a geom of ``kind`` ('box', 'cylinder', 'capsule', 'sphere'); returns its name."""
        if part not in PART_ID:
            raise ValueError(f"unknown part class {part!r}; known: {PART_CLASSES}")
        n = self._count.get(part, 0)
        self._count[part] = n + 1
        name = f"{part}{n}"
        gtype = getattr(mujoco.mjtGeom, f"mjGEOM_{kind.upper()}")
        args = dict(name=name, type=gtype, size=list(size) + [0] * (3 - len(size)), rgba=list(rgba),
                    contype=WORLD_CONTYPE, conaffinity=WORLD_CONAFFINITY, **kw)
        if fromto is not None:
            args["fromto"] = list(fromto)
        else:
            args["pos"] = list(pos)
        if quat is not None:
            args["quat"] = list(quat)
        body.add_geom(**args)
        self.parts[name] = part
        return name


def draw(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    """A uniform draw from ``bounds``; a fixed value (lo == hi) draws nothing, so that a
    range added to a generator leaves its other draws, and so its instances, unchanged."""
    lo, hi = bounds
    if lo > hi:
        raise ValueError(f"range {bounds} has lo > hi")
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def chance(rng: np.random.Generator, p: float) -> bool:
    """True with probability ``p``; ``p`` 0 draws nothing (as ``draw`` for a fixed value), so
    that an option added to a generator at 0 leaves its instances unchanged."""
    return p > 0 and bool(rng.uniform() < p)


def random_color(rng: np.random.Generator, lo: float = 0.25, hi: float = 0.9) -> tuple:
    return (*rng.uniform(lo, hi, size=3), 1.0)
