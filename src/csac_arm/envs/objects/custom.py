"""Bring your own object: an MJCF file, a part map and the joint to operate.

The object description is a JSON file (or the same fields as keyword arguments):

    {
      "mjcf": "my_cabinet.xml",          # path, relative to the JSON file
      "joint": "door_hinge",             # hinge or slide joint to operate
      "target": 1.2,                     # rad or m
      "relative_target": false,          # false: open to target; true: turn by target
      "init_range": [0.0, 0.05],         # initial joint position range
      "parts": {"handle_body": "handle", "door_panel": "door", "carcass": "cabinet"},
      "grasp_site": "grasp"              # optional: reach target and oracle grasp frame
    }

Keys of ``parts`` are body names (every geom of the body gets the class) or geom names
(overriding the body's class). Classes: handle, door, cabinet, fixlink, switchlink, other.
The MJCF worldbody must hold exactly one body (the root, placed on the table in front
of the robot with the task's pose randomisation), with the object's front towards -x.
Without ``grasp_site`` the reach target is the centre of the geoms of class handle
(switchlink for a turn task) and the scripted oracle is not available.
"""

from __future__ import annotations

import json
from pathlib import Path

import mujoco

from ..robot import WORLD_CONAFFINITY, WORLD_CONTYPE
from .base import PART_ID, ArticulatedObject


def load_custom_object(path: str | Path | None = None, **fields) -> ArticulatedObject:
    """Load a custom object from a JSON description ``path`` or from keyword fields."""
    base = Path(".")
    if path is not None:
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"custom object description {path} does not exist")
        try:
            desc = json.loads(path.read_text())
        except json.JSONDecodeError as err:
            raise ValueError(f"custom object description {path} is not valid JSON: {err}") from err
        base = path.parent
        desc.update(fields)
    else:
        desc = dict(fields)
    required = ("mjcf", "joint", "target", "parts")
    missing = [k for k in required if k not in desc]
    if missing:
        raise ValueError(f"custom object: missing field(s) {missing}; required: {list(required)}")
    unknown = set(desc) - {*required, "relative_target", "init_range", "grasp_site", "name"}
    if unknown:
        raise ValueError(f"custom object: unknown field(s) {sorted(unknown)}")
    mjcf = Path(desc["mjcf"])
    mjcf = mjcf if mjcf.is_absolute() else base / mjcf
    if not mjcf.is_file():
        raise FileNotFoundError(f"custom object: MJCF file {mjcf} does not exist")
    try:
        spec = mujoco.MjSpec.from_file(str(mjcf))
    except Exception as err:  # MuJoCo raises ValueError with the parser's message
        raise ValueError(f"custom object: cannot parse {mjcf}: {err}") from err
    roots = list(spec.worldbody.bodies)
    if len(roots) != 1:
        raise ValueError(f"custom object: {mjcf} worldbody must hold exactly one body, found {len(roots)}")

    joint = spec.joint(desc["joint"]) if desc["joint"] else None
    if joint is None:
        raise ValueError(f"custom object: joint {desc['joint']!r} not found in {mjcf}")
    if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
        raise ValueError(f"custom object: joint {desc['joint']!r} must be a hinge or slide joint")

    parts: dict[str, str] = {}
    for key, cls in desc["parts"].items():
        if cls not in PART_ID:
            raise ValueError(f"custom object: unknown part class {cls!r} for {key!r}; known: {list(PART_ID)}")
    for geom in spec.geoms:
        if not geom.name:
            raise ValueError(f"custom object: every geom must be named ({mjcf} has an unnamed geom)")
        geom.contype, geom.conaffinity = WORLD_CONTYPE, WORLD_CONAFFINITY
        body = geom.parent
        cls = desc["parts"].get(geom.name, desc["parts"].get(body.name))
        if cls is not None:
            parts[geom.name] = cls
    names = {g.name for g in spec.geoms} | {b.name for b in spec.bodies}
    stray = sorted(set(desc["parts"]) - names)
    if stray:
        raise ValueError(f"custom object: part map names {stray} are neither bodies nor geoms of {mjcf}")
    roots[0].name = "root"  # the scene places the object by this name
    grasp = desc.get("grasp_site")
    if grasp is not None and spec.site(grasp) is None:
        raise ValueError(f"custom object: grasp_site {grasp!r} not found in {mjcf}")
    init = tuple(float(x) for x in desc.get("init_range", (0.0, 0.0)))
    return ArticulatedObject(name=f"custom:{desc.get('name', mjcf.stem)}", category="custom", spec=spec,
                             joint=desc["joint"], target=float(desc["target"]),
                             relative_target=bool(desc.get("relative_target", False)), init_range=init,
                             parts=parts, grasp_site=grasp, params={"mjcf": str(mjcf)})
