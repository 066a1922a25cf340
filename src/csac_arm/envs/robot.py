"""The robot: a ROKAE xMate3 Pro 7-DOF arm with a Robotiq 2F-140-like gripper and a
hand-eye camera, built from primitives with ``mujoco.MjSpec``.

Figures (offsets, limits, inertials) come from ``shared/reference/robot_and_task_facts.md``.
Every element is named ``robot/...`` so that ids can be resolved once by name.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

ARM_JOINTS = tuple(f"joint{i}" for i in range(1, 8))

# (parent->child offset along z (m), axis, lower, upper, max vel (rad/s), max effort (N m))
_JOINT_TABLE = (
    (0.0, "z", -2.8783, 2.8783, 3.1416, 281.7),
    (0.34260487, "y", -2.0061, 2.0061, 2.6167, 338.1),
    (0.23743878, "z", -2.8783, 2.8783, 3.1416, 281.7),
    (0.15549959, "y", -2.0061, 2.0061, 3.1416, 281.7),
    (0.22044633, "z", -2.8783, 2.8783, 3.925, 99.6),
    (0.14512568, "y", -2.0061, 2.0061, 3.925, 99.6),
    (0.25090877, "z", -6.1928, 6.1928, 3.925, 99.6),
)
# (mass, com, diagonal inertia) for base, link1..link7
_INERTIALS = (
    (5.48267, (-0.0183, 0, 0.067), (0.056, 0.066, 0.035)),
    (3.37289, (0, -0.023, 0.295), (0.314, 0.310, 0.01)),
    (3.74765, (0, 0.032, 0.095), (0.074, 0.067, 0.014)),
    (3.38216, (0, -0.023, -0.048), (0.028, 0.025, 0.01)),
    (3.21031, (0, 0.037, 0.075), (0.027, 0.024, 0.007)),
    (1.7, (0, -0.025, -0.052), (0.022, 0.018, 0.0076)),
    (2.6002, (0, 0.02, 0.073), (0.016, 0.0156, 0.0042)),
    (1.50517, (0, 0.023, -0.044), (0.0037, 0.0021, 0.0030)),
)
# Capsule radius of each link's geometry (m): a little slimmer than the real covers.
_LINK_RADIUS = (0.065, 0.06, 0.055, 0.05, 0.045, 0.045, 0.04)
# Position gain of each joint's PD servo (N m / rad). Damping: dampratio 2, because MuJoCo
# sets kv from the inertia at qpos0 (arm upright), which underestimates it in working poses;
# with 2 a 0.05 rad target step overshoots by less than 15 % (tests/test_robot.py).
_KP = (2500.0, 2500.0, 1500.0, 1500.0, 600.0, 600.0, 300.0)

BASE_HEIGHT = 0.025  # arm base above the table anchor (m)
GRIPPER_OFFSET = 0.014  # gripper base along link7's z (m)
TCP_OFFSET = 0.225  # tool centre point along the gripper base's z (m)
FINGER_TRAVEL = 0.07  # each finger travels 0..70 mm: 0..140 mm stroke
PAD_HALF = (0.00375, 0.015, 0.035)  # finger pad box 7.5 x 30 x 70 mm (x: closing axis)
GRIP_FORCE = 125.0  # N, the 2F-140's maximum grip force
PAD_FRICTION = (1.5, 0.02, 0.002)

CAMERA_POS = (0.0, 0.075, 0.06)  # in the gripper frame: beside the palm, off the finger plane
CAMERA_LOOK_AT = (0.0, 0.0, 0.32)  # a point on the tool axis just past the TCP
CAMERA_FOVY = 42.0

# Collision groups: the robot (1) touches the world (2) but not itself.
ROBOT_CONTYPE, ROBOT_CONAFFINITY = 1, 0
ROBOT_GROUP = 1  # geom group of the robot (the world is group 0): ray casts can skip the robot
WORLD_CONTYPE, WORLD_CONAFFINITY = 2, 1
# A custom object's parts also collide with each other (bit 4 on both sides; MuJoCo still
# skips parent-child pairs), but not with the table.
SELF_COLLISION_BIT = 4

# Home configuration, solved in the arm's x-z plane by the law of cosines: TCP at
# (0.55, 0, 0.45) m, tool axis pitched 45 deg below horizontal, fingers closing along y.
HOME_QPOS = np.array([0.0, -0.407, 0.0, 1.792, 0.0, 0.970, 0.0])
SHOULDER = np.array([0.0, 0.0, BASE_HEIGHT + 0.34260487])  # joint2 centre in the world (m)
WRIST_TO_TCP = 0.25090877 + GRIPPER_OFFSET + TCP_OFFSET  # joint6 centre to TCP along the tool (m)


@dataclass(frozen=True)
class JointLimits:
    """Per-joint limits of the arm, arrays of shape (7,)."""

    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    max_effort: np.ndarray


def joint_limits() -> JointLimits:
    t = np.array([row[2:] for row in _JOINT_TABLE])
    return JointLimits(lower=t[:, 0], upper=t[:, 1], max_velocity=t[:, 2], max_effort=t[:, 3])


def _camera_xyaxes() -> list[float]:
    """Camera frame axes in the gripper frame: MuJoCo cameras look along their -z."""
    look = np.asarray(CAMERA_LOOK_AT) - np.asarray(CAMERA_POS)
    z = -look / np.linalg.norm(look)
    x = np.array([1.0, 0.0, 0.0])  # image x along the finger closing axis
    y = np.cross(z, x)
    return [*x, *(y / np.linalg.norm(y))]


def add_robot(spec: mujoco.MjSpec, parent: mujoco.MjsBody | None = None) -> None:
    """Add the arm, gripper, TCP site and hand camera to ``spec`` under ``parent``."""
    parent = parent if parent is not None else spec.worldbody
    cap = mujoco.mjtGeom.mjGEOM_CAPSULE
    body = parent.add_body(name="robot/base", pos=[0, 0, BASE_HEIGHT])
    _set_inertial(body, _INERTIALS[0])
    body.add_geom(name="robot/base_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[0.08, 0.05, 0], pos=[0, 0, 0.05], rgba=[0.85, 0.85, 0.85, 1],
                  contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, group=ROBOT_GROUP)
    for i, (offset, axis, lo, hi, _vel, effort) in enumerate(_JOINT_TABLE):
        body = body.add_body(name=f"robot/link{i + 1}", pos=[0, 0, offset])
        body.gravcomp = 1.0  # the real controller compensates gravity
        _set_inertial(body, _INERTIALS[i + 1])
        body.add_joint(name=f"robot/{ARM_JOINTS[i]}", type=mujoco.mjtJoint.mjJNT_HINGE,
                       axis=[0, 0, 1] if axis == "z" else [0, 1, 0], range=[lo, hi],
                       limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.1, damping=0.5,
                       actfrcrange=[-effort, effort])
        # Capsules span from this joint to the next one (facts: link3/link5 offsets).
        length = _JOINT_TABLE[i + 1][0] if i + 1 < len(_JOINT_TABLE) else GRIPPER_OFFSET
        start = 0.11 if i == 0 else 0.0  # link1's capsule stays clear of the table top
        body.add_geom(name=f"robot/link{i + 1}_geom", type=cap,
                      fromto=[0, 0, start, 0, 0, max(length, 1e-3)], size=[_LINK_RADIUS[i], 0, 0],
                      rgba=[0.9, 0.9, 0.92, 1] if i % 2 == 0 else [0.3, 0.3, 0.35, 1],
                      contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, density=0, group=ROBOT_GROUP)
        act = spec.add_actuator(name=f"robot/{ARM_JOINTS[i]}_servo", target=f"robot/{ARM_JOINTS[i]}",
                                trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.set_to_position(kp=_KP[i], dampratio=2.0)
        act.ctrlrange = [lo, hi]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-effort, effort]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    _add_gripper(spec, body)


def _set_inertial(body: mujoco.MjsBody, inertial) -> None:
    mass, com, diag = inertial
    body.explicitinertial = True
    body.mass = mass
    body.ipos = list(com)
    body.inertia = list(diag)


def _add_gripper(spec: mujoco.MjSpec, link7: mujoco.MjsBody) -> None:
    box = mujoco.mjtGeom.mjGEOM_BOX
    # Gripper base: 0.014 m along link7's z, rotated -90 deg about z (facts file).
    grip = link7.add_body(name="robot/gripper_base", pos=[0, 0, GRIPPER_OFFSET],
                          quat=[np.cos(-np.pi / 4), 0, 0, np.sin(-np.pi / 4)])
    grip.gravcomp = 1.0
    grip.explicitinertial = True
    grip.mass, grip.ipos, grip.inertia = 0.8, [0, 0, 0.06], [0.002, 0.002, 0.001]
    style = dict(contype=ROBOT_CONTYPE, conaffinity=ROBOT_CONAFFINITY, density=0, group=ROBOT_GROUP)
    grip.add_geom(name="robot/palm_geom", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                  size=[0.045, 0.055, 0], pos=[0, 0, 0.055], rgba=[0.15, 0.15, 0.15, 1], **style)
    grip.add_geom(name="robot/knuckle_geom", type=box, size=[0.085, 0.02, 0.012],
                  pos=[0, 0, 0.122], rgba=[0.2, 0.2, 0.2, 1], **style)
    grip.add_site(name="robot/tcp", pos=[0, 0, TCP_OFFSET], size=[0.005, 0, 0],
                  rgba=[1, 0, 0, 0.5], group=4)
    grip.add_camera(name="robot/hand_camera", pos=list(CAMERA_POS), fovy=CAMERA_FOVY,
                    xyaxes=_camera_xyaxes())
    grip.add_geom(name="robot/camera_geom", type=box, size=[0.045, 0.012, 0.013],
                  pos=[CAMERA_POS[0], CAMERA_POS[1] + 0.005, CAMERA_POS[2] - 0.02],
                  rgba=[0.1, 0.1, 0.12, 1], **style)
    for side, sign in (("left", 1.0), ("right", -1.0)):
        finger = grip.add_body(name=f"robot/{side}_finger", pos=[0, 0, 0])
        finger.gravcomp = 1.0
        finger.explicitinertial = True
        finger.mass, finger.ipos, finger.inertia = 0.1, [0, 0, 0.19], [1e-4, 1e-4, 2e-5]
        finger.add_joint(name=f"robot/{side}_finger_joint", type=mujoco.mjtJoint.mjJNT_SLIDE,
                         axis=[sign, 0, 0], range=[0, FINGER_TRAVEL],
                         limited=mujoco.mjtLimited.mjLIMITED_TRUE, armature=0.01, damping=5.0)
        pad_x = sign * PAD_HALF[0]
        finger.add_geom(name=f"robot/{side}_pad", type=box, size=list(PAD_HALF),
                        pos=[pad_x, 0, TCP_OFFSET], friction=list(PAD_FRICTION), condim=4,
                        rgba=[0.35, 0.35, 0.4, 1], priority=1, **style)
        # The finger bar behind the pad, from the knuckle down to the pad's tip.
        finger.add_geom(name=f"robot/{side}_finger_geom", type=box, size=[0.005, 0.014, 0.072],
                        pos=[sign * (2 * PAD_HALF[0] + 0.005), 0, 0.188],
                        rgba=[0.2, 0.2, 0.22, 1], **style)
    # One actuated DOF: the right finger mirrors the left through an equality constraint.
    spec.add_equality(name="robot/finger_coupling", type=mujoco.mjtEq.mjEQ_JOINT,
                      name1="robot/left_finger_joint", name2="robot/right_finger_joint",
                      data=[0, 1] + [0] * 10)
    act = spec.add_actuator(name="robot/gripper_servo", target="robot/left_finger_joint",
                            trntype=mujoco.mjtTrn.mjTRN_JOINT)
    act.set_to_position(kp=4000.0, dampratio=1.0)
    act.ctrlrange = [0, FINGER_TRAVEL]
    act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    act.forcerange = [-GRIP_FORCE, GRIP_FORCE]
    act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
