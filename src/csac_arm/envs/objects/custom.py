"""Bring your own object: an MJCF file, a part map and the joint to operate.

The object description is a JSON file (or the same fields as keyword arguments):

    {
      "mjcf": "my_cabinet.xml",          # path, relative to the JSON file
      "joint": "door_hinge",             # hinge or slide joint to operate
      "target": 1.2,                     # rad or m
      "relative_target": false,          # false: open to target; true: turn by target
      "init_range": [0.0, 0.05],         # initial joint position range
      "parts": {"handle_body": "handle", "door_panel": "door", "carcass": "cabinet"},
      "grasp_site": "grasp",             # optional: reach target and oracle grasp frame, a site
                                         #   of the MJCF or {"body", "pos", "zaxis", "xaxis"}
                                         #   (a new site in that body's frame: no MJCF edit)
      "target_part": "handle",           # optional: the part class reached and grasped
      "self_collision": true,            # optional: the object's parts collide with each other
      "angle": "radian",                 # optional: the MJCF's angle unit, where its file does
                                         #   not say (MuJoCo's default is degree)
      "placement": {"pos": [0, 0, 0.3], "euler": [0, 0, 90]}, # optional: m and degrees (xyz),
                                         #   applied to the root on top of its own pose
      "body": "cabinet",                 # optional: take this body's subtree out of a larger
                                         #   scene file (mjcf_body.py says what is kept)
      "fixed_joints": {"latch": 1.2}     # optional: other joints of the source held at a
    }                                    #   position (rad or m): a latch open, a lock released

Keys of ``parts`` are body names (every geom of the body gets the class) or geom names
(overriding the body's class). Classes: handle, door, cabinet, fixlink, switchlink, other.
The MJCF worldbody must hold exactly one body, or ``body`` names the one to take. That body
is the root, placed on the table in front of the robot with the task's pose randomisation,
with the object's front towards -x.
The root's own ``pos`` and orientation are kept as an offset from that placement.
Without ``grasp_site`` the reach target is the centre of the geoms of the target part
(``target_part``: default switchlink for a turn task, else handle) and the scripted
oracle is not available.

Third-party assets load as they are: unnamed geoms are named ``<body>_geom<k>``; geoms the
source makes visual-only (contype = conaffinity = 0) stay visual-only (rendered and
labelled, never touched); every other geom collides with the robot and, unless
``self_collision`` is false, with the object's other parts (MuJoCo skips parent-child
body pairs), so that e.g. a cabinet's door stops against its neighbour and not only at
its joint limit. Parts that already overlap at the initial joint position are an error
that names them (overlapping visual hulls are the usual cause). The description is
checked against the compiled model: the target must be non-zero and inside the joint's
range (a joint that opens towards negative q needs a negative target), ``init_range``
inside the range, and the grasp site's z axis must point into the part. A negative
target is normalised away: the joint's axis is reversed (range, init_range and target
negated), so that every object presents opening (or turning) as positive q to the task
and to the policies (``params['flipped']`` records it). Likewise the grasp site's closing
axis (x) is turned to the procedural objects' sign (+y or +z of the object frame).
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import mujoco
import numpy as np

from ..robot import SELF_COLLISION_BIT, WORLD_CONAFFINITY, WORLD_CONTYPE
from .base import PART_ID, ArticulatedObject
from .custom_checks import check_against_model
from .mjcf_body import body_spec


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
    unknown = set(desc) - {*required, "relative_target", "init_range", "grasp_site", "name", "target_part",
                           "self_collision", "angle", "placement", "body", "fixed_joints"}
    if unknown:
        raise ValueError(f"custom object: unknown field(s) {sorted(unknown)}")
    mjcf = Path(desc["mjcf"])
    mjcf = mjcf if mjcf.is_absolute() else base / mjcf
    if not mjcf.is_file():
        raise FileNotFoundError(f"custom object: MJCF file {mjcf} does not exist")
    if "body" in desc:  # one body of another suite's scene file, without the rest of it
        spec = body_spec(mjcf, desc["body"])
    else:
        try:
            spec = mujoco.MjSpec.from_file(str(mjcf))
        except Exception as err:  # MuJoCo raises ValueError with the parser's message
            hint = ("; for one body of another suite's scene, \"body\": NAME loads its subtree without the "
                    "includes" if "include" in str(err) else "")
            raise ValueError(f"custom object: cannot parse {mjcf}: {err}{hint}") from err
    if "angle" in desc:  # suites that set the unit in their own top-level file (robosuite: radian)
        if desc["angle"] not in ("radian", "degree"):
            raise ValueError(f"custom object: angle must be 'radian' or 'degree', got {desc['angle']!r}")
        spec.compiler.degree = desc["angle"] == "degree"
    roots = list(spec.worldbody.bodies)
    if len(roots) != 1:
        raise ValueError(f"custom object: {mjcf} worldbody must hold exactly one body, found {len(roots)}; "
                         f"\"body\": NAME takes one body's subtree out of a larger scene")

    _name_unnamed(spec.joints, "joint")  # third-party assets name few joints and geoms
    joint = spec.joint(desc["joint"]) if desc["joint"] else None
    if joint is None:
        raise ValueError(f"custom object: joint {desc['joint']!r} not found in {mjcf}; its joints: "
                         f"{[j.name for j in spec.joints]}")
    if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
        raise ValueError(f"custom object: joint {desc['joint']!r} must be a hinge or slide joint")

    if "fixed_joints" in desc:  # before the parts' checks: the overlap check sees the fixed pose
        _fix_joints(spec, desc["fixed_joints"], desc["joint"], mjcf)

    parts: dict[str, str] = {}
    for key, cls in desc["parts"].items():
        if cls not in PART_ID:
            raise ValueError(f"custom object: unknown part class {cls!r} for {key!r}; known: {list(PART_ID)}")
    if desc.get("target_part", "handle") not in PART_ID:
        raise ValueError(f"custom object: unknown target_part {desc['target_part']!r}; known: {list(PART_ID)}")
    self_collision = desc.get("self_collision", True)
    if not isinstance(self_collision, bool):
        raise ValueError(f"custom object: self_collision must be true or false, got {self_collision!r}")
    extra = SELF_COLLISION_BIT if self_collision else 0
    _name_unnamed(spec.geoms, "geom")
    for geom in spec.geoms:
        body = geom.parent
        if geom.contype or geom.conaffinity:  # visual-only geoms of the source stay so
            geom.contype, geom.conaffinity = WORLD_CONTYPE | extra, WORLD_CONAFFINITY | extra
        cls = desc["parts"].get(geom.name, desc["parts"].get(body.name))
        if cls is not None:
            parts[geom.name] = cls
    names = {g.name for g in spec.geoms} | {b.name for b in spec.bodies}
    stray = sorted(set(desc["parts"]) - names)
    if stray:
        raise ValueError(f"custom object: part map names {stray} are neither bodies nor geoms of {mjcf}")
    grasp = desc.get("grasp_site")
    if isinstance(grasp, dict):  # before the root's renaming: the frame may name the root body
        grasp = _add_grasp_site(spec, grasp)
    roots[0].name = "root"  # the scene places the object by this name
    if grasp is not None and spec.site(grasp) is None:
        raise ValueError(f"custom object: grasp_site {grasp!r} not found in {mjcf}")
    init = tuple(float(x) for x in desc.get("init_range", (0.0, 0.0)))
    if len(init) != 2 or init[0] > init[1]:
        raise ValueError(f"custom object: init_range must be [low, high] with low <= high, got {list(init)}")
    target = float(desc["target"])
    flipped = target < 0
    if flipped:  # one convention for every object: opening (or the turn) is positive q
        target, init = _flip_joint(joint, target, init)
    obj = ArticulatedObject(name=f"custom:{desc.get('name', mjcf.stem)}", category="custom", spec=spec,
                            joint=desc["joint"], target=target,
                            relative_target=bool(desc.get("relative_target", False)), init_range=init,
                            parts=parts, grasp_site=grasp, params={"mjcf": str(mjcf)},
                            part=desc.get("target_part"))
    root_pos, root_quat = check_against_model(obj, mjcf)
    if "placement" in desc:  # a source whose front is not -x, or whose origin is not on the table
        root_pos, root_quat = _place(desc["placement"], root_pos, root_quat)
    obj.params.update(root_pos=root_pos, root_quat=root_quat, flipped=flipped, self_collision=self_collision)
    # Two objects of one MJCF file (a cabinet's two doors) differ in joint, target, parts...
    digest = json.dumps(dict(mjcf=str(mjcf.resolve()), **{k: v for k, v in desc.items() if k != "mjcf"}),
                        sort_keys=True, default=str)
    obj.uid = hashlib.sha1(digest.encode()).hexdigest()[:12]
    return obj


def _name_unnamed(elements, kind: str) -> None:
    """Name every unnamed element ``<body>_<kind><k>``, unique among the names already taken."""
    taken = {e.name for e in elements if e.name}
    for e in elements:
        if not e.name:
            k = 0
            while f"{e.parent.name or 'body'}_{kind}{k}" in taken:
                k += 1
            e.name = f"{e.parent.name or 'body'}_{kind}{k}"
            taken.add(e.name)


def _place(placement: dict, pos: list[float], quat: list[float]) -> tuple[list[float], list[float]]:
    """The root pose (pos, quat) moved by ``placement`` {"pos": m, "euler": degrees, xyz}."""
    if not isinstance(placement, dict) or not set(placement) <= {"pos", "euler"}:
        raise ValueError(f"custom object: placement must be {{\"pos\": [x, y, z], \"euler\": [rx, ry, rz]}}, "
                         f"got {placement!r}")
    shift = np.asarray(placement.get("pos", (0.0, 0.0, 0.0)), dtype=float)
    euler = np.radians(np.asarray(placement.get("euler", (0.0, 0.0, 0.0)), dtype=float))
    if shift.shape != (3,) or euler.shape != (3,):
        raise ValueError(f"custom object: placement pos and euler must be 3 numbers each, got {placement!r}")
    turn = np.array([1.0, 0.0, 0.0, 0.0])
    for axis, angle in zip(np.eye(3), euler):  # extrinsic x, then y, then z
        q = np.empty(4)
        mujoco.mju_axisAngle2Quat(q, axis, angle)
        mujoco.mju_mulQuat(turn, q, turn.copy())
    rot, out = np.empty(9), np.empty(4)
    mujoco.mju_quat2Mat(rot, turn)
    mujoco.mju_mulQuat(out, turn, np.asarray(quat, dtype=float))
    return (shift + rot.reshape(3, 3) @ np.asarray(pos, dtype=float)).tolist(), out.tolist()


def _add_grasp_site(spec, frame: dict) -> str:
    """A grasp site described in the JSON instead of the MJCF: {"body": name, "pos": [x, y, z],
    "zaxis": approach direction into the part, "xaxis": the fingers' closing axis}, all in
    the body's frame. Returns its name."""
    need = ("body", "pos", "zaxis", "xaxis")
    if set(frame) != set(need):
        raise ValueError(f"custom object: grasp_site as an object needs exactly the fields {list(need)}, "
                         f"got {sorted(frame)}")
    body = spec.body(frame["body"])
    if body is None:
        raise ValueError(f"custom object: grasp_site body {frame['body']!r} not found")
    z, x = (np.asarray(frame[k], dtype=float) for k in ("zaxis", "xaxis"))
    if z.shape != (3,) or x.shape != (3,) or np.linalg.norm(z) == 0 or np.linalg.norm(x) == 0:
        raise ValueError(f"custom object: grasp_site zaxis and xaxis must be non-zero 3-vectors, got {z}, {x}")
    z = z / np.linalg.norm(z)
    x = x - np.dot(x, z) * z
    if np.linalg.norm(x) < 1e-6:
        raise ValueError("custom object: grasp_site xaxis must not be parallel to zaxis")
    x = x / np.linalg.norm(x)
    quat = np.empty(4)
    mujoco.mju_mat2Quat(quat, np.column_stack([x, np.cross(z, x), z]).reshape(-1))
    name = "grasp_site"
    while spec.site(name) is not None:
        name += "_"
    body.add_site(name=name, pos=[float(v) for v in frame["pos"]], quat=quat.tolist(), size=[0.005, 0.005, 0.005])
    return name


def _flip_joint(joint, target: float, init: tuple[float, float]) -> tuple[float, tuple[float, float]]:
    """Present a joint that opens towards negative q as one that opens towards positive q:
    the same motion about (along) the reversed axis. Returns the target and init_range in
    the flipped coordinate."""
    joint.axis = [-float(a) for a in joint.axis]
    lo, hi = (float(x) for x in joint.range)
    joint.range = [-hi, -lo]
    joint.ref, joint.springref = -float(joint.ref), -float(joint.springref)
    return -target, (-init[1], -init[0])


def _fix_joints(spec, fixed: dict, task_joint: str, mjcf: Path) -> None:
    """Hold other joints of the source at a position: each is removed, and its body posed as
    the joint at that position poses it (a door's latch held open, so that the door is only
    a hinge). Positions in rad or m, as the target."""
    if not isinstance(fixed, dict) or not fixed:
        raise ValueError(f"custom object: fixed_joints must be {{\"joint name\": position (rad or m)}}, got {fixed!r}")
    try:
        model = spec.copy().compile()
    except Exception as err:
        raise ValueError(f"custom object: {mjcf} does not compile: {err}") from err
    bodies = set()
    for name, q in fixed.items():
        joint = spec.joint(name)
        if joint is None:
            raise ValueError(f"custom object: fixed_joints names {name!r}, not a joint of {mjcf}; its joints: "
                             f"{[j.name for j in spec.joints]}")
        if name == task_joint:
            raise ValueError(f"custom object: fixed_joints names {name!r}, the joint to operate")
        if joint.type not in (mujoco.mjtJoint.mjJNT_HINGE, mujoco.mjtJoint.mjJNT_SLIDE):
            raise ValueError(f"custom object: fixed joint {name!r} must be a hinge or slide joint")
        if not isinstance(q, (int, float)) or isinstance(q, bool):
            raise ValueError(f"custom object: fixed_joints[{name!r}] must be a number (rad or m), got {q!r}")
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        lo, hi = (float(x) for x in model.jnt_range[j])
        if model.jnt_limited[j] and not lo <= q <= hi:
            raise ValueError(f"custom object: fixed_joints[{name!r}] = {q} lies outside the joint's range [{lo}, {hi}]")
        b = int(model.jnt_bodyid[j])
        if b in bodies:
            raise ValueError(f"custom object: fixed_joints holds two joints of body {joint.parent.name!r}; one per body")
        bodies.add(b)
        pos, quat = model.body_pos[b].copy(), model.body_quat[b].copy()
        rot = np.empty(9)
        mujoco.mju_quat2Mat(rot, quat)
        rot = rot.reshape(3, 3)
        p, a = model.jnt_pos[j], model.jnt_axis[j]
        d = float(q) - float(model.qpos0[model.jnt_qposadr[j]])  # the body's file pose is the joint at ref
        if joint.type == mujoco.mjtJoint.mjJNT_HINGE:  # rotate about the axis through the joint's anchor
            dq, turn = np.empty(4), np.empty(9)
            mujoco.mju_axisAngle2Quat(dq, a, d)
            mujoco.mju_quat2Mat(turn, dq)
            pos = pos + rot @ (p - turn.reshape(3, 3) @ p)
            mujoco.mju_mulQuat(quat, quat.copy(), dq)
        else:
            pos = pos + rot @ (a * d)
        body = joint.parent
        body.pos, body.quat = pos.tolist(), quat.tolist()
        body.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT  # else a file's euler would override quat
        spec.delete(joint)
