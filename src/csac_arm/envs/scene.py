"""Scene assembly: table, lights, robot and one articulated object, compiled once per
object; every name the env needs is resolved to an id here, once."""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ..common.config import TaskConfig
from . import robot
from .objects import PART_ID, ArticulatedObject

OBJECT_PREFIX = "object/"
TABLE_SIZE = (0.9, 0.9, 0.4)  # half sizes (m); the top is the world anchor z = 0
SCENE_CAMERA_POS = (0.1, -1.75, 1.25)  # third-person view from the robot's right front
SCENE_CAMERA_TARGET = (0.55, 0.0, 0.3)


def look_at_xyaxes(pos: np.ndarray, target: np.ndarray) -> list[float]:
    """MuJoCo camera xyaxes looking from ``pos`` at ``target`` with world z up."""
    forward = (target - pos) / np.linalg.norm(target - pos)
    x = np.cross(forward, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return [*x, *np.cross(x, forward)]


def build_spec(obj: ArticulatedObject, cfg: TaskConfig) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = f"csac_arm-{obj.name}"
    spec.compiler.degree = False  # every angle in this code base is in radians
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC  # stable frictional grasps
    spec.option.impratio = 10.0
    spec.option.noslip_iterations = 0
    # Cheap GL: no shadows, no reflections, no multisampling (see DEVELOPERS.md).
    spec.visual.quality.shadowsize = 0
    spec.visual.quality.offsamples = 0
    # Coarser tessellation of capsules and cylinders: the software GL renderer's cost is
    # mostly triangles; 12 slices instead of 28 take a hand-camera frame from 6.5 to 4.2 ms.
    spec.visual.quality.numslices = 12
    spec.visual.quality.numstacks = 4
    spec.visual.map.znear = 0.01
    spec.visual.global_.offwidth = max(cfg.render_width, cfg.image_width)
    spec.visual.global_.offheight = max(cfg.render_height, cfg.image_height)
    spec.stat.extent = 2.0
    spec.visual.headlight.ambient = [0.25, 0.25, 0.25]
    spec.visual.headlight.diffuse = [0.4, 0.4, 0.4]

    world = spec.worldbody
    world.add_light(name="light_key", pos=[0.3, -0.6, 2.0], dir=[0, 0.3, -1], diffuse=[0.7, 0.7, 0.7],
                    castshadow=False)
    world.add_light(name="light_fill", pos=[-0.5, 0.8, 1.5], dir=[0.3, -0.4, -1], diffuse=[0.35, 0.35, 0.35],
                    castshadow=False)
    world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(TABLE_SIZE),
                   pos=[0.6, 0, -TABLE_SIZE[2]], rgba=[0.55, 0.5, 0.45, 1],
                   contype=robot.WORLD_CONTYPE, conaffinity=robot.WORLD_CONAFFINITY)
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[4, 4, 0.1],
                   pos=[0, 0, -2 * TABLE_SIZE[2]], rgba=[0.3, 0.32, 0.35, 1], contype=0, conaffinity=0)
    world.add_camera(name="scene_camera", pos=list(SCENE_CAMERA_POS), fovy=45,
                     xyaxes=look_at_xyaxes(np.array(SCENE_CAMERA_POS), np.array(SCENE_CAMERA_TARGET)))
    robot.add_robot(spec)
    frame = world.add_frame(name="object_frame")
    spec.attach(obj.spec.copy(), prefix=OBJECT_PREFIX, frame=frame)
    return spec


@dataclass
class Scene:
    """A compiled scene and the ids the env uses."""

    obj: ArticulatedObject
    model: mujoco.MjModel
    arm_qpos: np.ndarray  # (7,) qpos addresses of the arm joints
    arm_dof: np.ndarray  # (7,) dof addresses of the arm joints
    arm_act: np.ndarray  # (7,) actuator ids of the arm servos
    gripper_act: int
    finger_qpos: np.ndarray  # (2,) qpos addresses of left, right finger
    finger_dof: np.ndarray
    tcp_site: int
    hand_camera: int
    scene_camera: int
    root_body: int
    obj_joint: int
    obj_qpos: int
    obj_dof: int
    moving_body: int  # the body the operated joint moves
    grasp_site: int  # -1 if the object has none
    geom_part: np.ndarray  # (ngeom,) part class id of every geom
    target_geoms: np.ndarray  # geoms of the target part class on the moving subtree
    pad_geoms: np.ndarray  # (2,) left and right pad
    hinge: bool  # True: revolute joint, False: prismatic
    face_geoms: np.ndarray  # colliding object geoms of another class than the target, none its own (``grasp_depths``)


def compile_scene(obj: ArticulatedObject, cfg: TaskConfig) -> Scene:
    spec = build_spec(obj, cfg)
    try:
        model = spec.compile()
    except Exception as err:
        raise ValueError(f"object {obj.name!r} does not compile into a scene: {err}") from err
    name = lambda kind, n: mujoco.mj_name2id(model, kind, n)  # noqa: E731
    J, B, G, S, A, C = (mujoco.mjtObj.mjOBJ_JOINT, mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM,
                        mujoco.mjtObj.mjOBJ_SITE, mujoco.mjtObj.mjOBJ_ACTUATOR, mujoco.mjtObj.mjOBJ_CAMERA)
    arm_j = [name(J, f"robot/{j}") for j in robot.ARM_JOINTS]
    fingers = [name(J, "robot/left_finger_joint"), name(J, "robot/right_finger_joint")]
    obj_joint = name(J, OBJECT_PREFIX + obj.joint)
    if obj_joint < 0:
        raise ValueError(f"object {obj.name!r}: joint {obj.joint!r} not found after attaching")
    moving = int(model.jnt_bodyid[obj_joint])

    geom_part = np.full(model.ngeom, PART_ID["other"], dtype=np.int16)
    for gname, cls in obj.parts.items():
        gid = name(G, OBJECT_PREFIX + gname)
        if gid < 0:
            raise ValueError(f"object {obj.name!r}: part geom {gname!r} not found")
        geom_part[gid] = PART_ID[cls]
    # The target part: geoms of the target class in the moving body's subtree.
    subtree = {moving}
    for b in range(model.nbody):
        if int(model.body_parentid[b]) in subtree:
            subtree.add(b)
    target_cls = PART_ID[obj.target_part]
    target = [g for g in range(model.ngeom) if geom_part[g] == target_cls and int(model.geom_bodyid[g]) in subtree]
    if not target:  # no geom of the class: the moving part's geoms stand in for it
        target = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in subtree]
    if not target:
        raise ValueError(f"object {obj.name!r}: the operated joint {obj.joint!r} moves no geom, so there is no "
                         f"part to reach; label the moving part's geoms {obj.target_part!r} in the part map")
    grasp = name(S, OBJECT_PREFIX + obj.grasp_site) if obj.grasp_site else -1
    root = name(B, OBJECT_PREFIX + "root")
    in_object = {root}
    for b in range(model.nbody):
        if int(model.body_parentid[b]) in in_object:
            in_object.add(b)
    collides = (model.geom_contype | model.geom_conaffinity) != 0
    # Not the target's own geoms either: where the part map names no geom of the target class,
    # the moving subtree is the target, and its panel must not read as the face behind itself.
    tset = set(target)
    face = [g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in in_object and geom_part[g] != target_cls
            and g not in tset and collides[g]]
    return Scene(
        obj=obj, model=model,
        arm_qpos=np.array([model.jnt_qposadr[j] for j in arm_j]),
        arm_dof=np.array([model.jnt_dofadr[j] for j in arm_j]),
        arm_act=np.array([name(A, f"robot/{j}_servo") for j in robot.ARM_JOINTS]),
        gripper_act=name(A, "robot/gripper_servo"),
        finger_qpos=np.array([model.jnt_qposadr[j] for j in fingers]),
        finger_dof=np.array([model.jnt_dofadr[j] for j in fingers]),
        tcp_site=name(S, "robot/tcp"), hand_camera=name(C, "robot/hand_camera"),
        scene_camera=name(C, "scene_camera"), root_body=root,
        obj_joint=obj_joint, obj_qpos=int(model.jnt_qposadr[obj_joint]), obj_dof=int(model.jnt_dofadr[obj_joint]),
        moving_body=moving, grasp_site=grasp, geom_part=geom_part, target_geoms=np.array(target),
        pad_geoms=np.array([name(G, "robot/left_pad"), name(G, "robot/right_pad")]),
        hinge=int(model.jnt_type[obj_joint]) == mujoco.mjtJoint.mjJNT_HINGE,
        face_geoms=np.array(face, dtype=np.int64),
    )


MAX_DEPTH = 0.15
"""``grasp_depths``' face depth when nothing is in the way within this distance (m) of the
grasp point: beyond the fingers' reach past it, so no face to meet."""
_RAY_BACK = 0.10  # m: the rays start this far out along the approach axis, clear of the handle


def _ray_to(scene: Scene, data: mujoco.MjData, geoms, pnt: np.ndarray, vec: np.ndarray) -> float:
    """Distance along the unit ray (pnt, vec) to the nearest of ``geoms``; inf if none is hit."""
    m, d, best = scene.model, data, np.inf
    for g in geoms:
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH:
            dist = mujoco.mj_rayMesh(m, d, int(g), pnt, vec)
        elif m.geom_type[g] in (mujoco.mjtGeom.mjGEOM_HFIELD, mujoco.mjtGeom.mjGEOM_SDF):
            continue  # on none of the generated or foreign objects' parts
        else:
            dist = mujoco.mju_rayGeom(d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g], pnt, vec, int(m.geom_type[g]))
        if 0.0 <= dist < best:
            best = dist
    return float(best)


def grasp_depths(scene: Scene, data: mujoco.MjData) -> tuple[float, float]:
    """Where the grasped section and the object behind it lie along the grasp frame's
    approach axis (its z, the tool's way in), measured from the grasp point (m):
    (handle depth, face depth). The handle depth is that of the target part's near surface:
    negative where the site sits in the handle (minus a bar's radius, minus half a knob's
    length), positive where the site stands off a handle closer to its face than
    ``PAD_CLEARANCE`` (``handles.add_grasp_site``); where the ray misses the part (a foreign
    handle beside the site's axis), the depth of its geoms' mean centre along the axis. The
    face depth is that of the nearest other colliding geom of the object: how deep the
    fingers may reach before they meet the face (``MAX_DEPTH`` if beyond it). Both come from
    rays cast from ``_RAY_BACK`` out along the axis, so any object with a grasp site has
    them, a foreign one too. Without a grasp site (no approach axis): (0, ``MAX_DEPTH``), what
    a site inside a handle with nothing behind it would read; a version-3 policy on such an
    object is told nothing by them (every generated object has a site)."""
    if scene.grasp_site < 0:
        return 0.0, MAX_DEPTH
    d = data
    vec = d.site_xmat[scene.grasp_site].reshape(3, 3)[:, 2].astype(np.float64)
    start = d.site_xpos[scene.grasp_site] - _RAY_BACK * vec
    handle = _ray_to(scene, d, scene.target_geoms, start, vec) - _RAY_BACK
    face = _ray_to(scene, d, scene.face_geoms, start, vec) - _RAY_BACK
    if not np.isfinite(handle):
        centre = d.geom_xpos[scene.target_geoms].mean(axis=0)
        handle = float((centre - d.site_xpos[scene.grasp_site]) @ vec)
    return float(handle), float(min(face, MAX_DEPTH))
