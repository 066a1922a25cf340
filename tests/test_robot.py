"""The arm against the facts file: kinematics, limits, servos, gripper, camera."""

import mujoco
import numpy as np
import pytest

from csac_arm.common.config import TaskConfig
from csac_arm.envs import OpenDrawerEnv, robot
from csac_arm.envs.kinematics import ArmIK, tool_rotation

CHAIN = (0.34260487 + 0.23743878 + 0.15549959 + 0.22044633 + 0.14512568 + 0.25090877)


@pytest.fixture(scope="module")
def env():
    e = OpenDrawerEnv()
    e.reset(seed=0)
    return e


def test_zero_configuration_tcp_height(env):
    sc, m = env.scene, env.scene.model
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    expected = robot.BASE_HEIGHT + CHAIN + robot.GRIPPER_OFFSET + robot.TCP_OFFSET
    np.testing.assert_allclose(d.site_xpos[sc.tcp_site], [0, 0, expected], atol=1e-9)


def test_limits_inertials_and_effort_match_facts(env):
    m, sc = env.scene.model, env.scene
    lim = robot.joint_limits()
    np.testing.assert_allclose(lim.upper, [2.8783, 2.0061, 2.8783, 2.0061, 2.8783, 2.0061, 6.1928])
    np.testing.assert_allclose(lim.max_effort, [281.7, 338.1, 281.7, 281.7, 99.6, 99.6, 99.6])
    jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, f"robot/{j}") for j in robot.ARM_JOINTS]
    np.testing.assert_allclose(m.jnt_range[jids, 1], lim.upper)
    np.testing.assert_allclose(m.actuator_forcerange[sc.arm_act, 1], lim.max_effort)
    link1 = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "robot/link1")
    assert m.body_mass[link1] == pytest.approx(3.37289)
    np.testing.assert_allclose(m.body_ipos[link1], [0, -0.023, 0.295])
    assert m.opt.timestep == 0.002 and env.cfg.substeps == 25


def test_pd_tracks_a_step_without_oscillation():
    env = OpenDrawerEnv()
    env.reset(seed=0)
    for _ in range(20):
        env.step(np.zeros(8))
    start = env.data.qpos[env.scene.arm_qpos].copy()
    action = np.zeros(8)
    action[:7] = 1.0  # every joint target +0.05 rad
    env.step(action)
    errors = []
    for _ in range(10):
        env.step(np.zeros(8))
        errors.append(env.data.qpos[env.scene.arm_qpos] - (start + 0.05))
    errors = np.array(errors)
    assert np.abs(errors[-1]).max() < 0.003  # settled on the new target
    assert errors.max() < 0.01  # overshoot below 20 % of the step


def test_gripper_stroke_is_140_mm():
    env = OpenDrawerEnv(config=TaskConfig(pose_x=(1.5, 1.5)))  # object out of reach: nothing in the way
    env.reset(seed=0)
    for grip, expected in ((-1.0, 0.14), (1.0, 0.0)):
        for _ in range(15):
            obs, *_ = env.step(np.r_[np.zeros(7), grip])
        assert obs["gripper"][0] == pytest.approx(expected, abs=2e-3)


def test_hand_camera(env):
    m, sc = env.scene.model, env.scene
    assert m.cam_fovy[sc.hand_camera] == pytest.approx(42.0)
    assert mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, m.cam_bodyid[sc.hand_camera]) == "robot/gripper_base"
    k = env.camera_intrinsics()
    assert k[0, 2] == 128 and k[1, 2] == 72
    # the camera looks along the tool axis: the TCP projects near the image centre column
    d = env.data
    pc = d.cam_xmat[sc.hand_camera].reshape(3, 3).T @ (d.site_xpos[sc.tcp_site] - d.cam_xpos[sc.hand_camera])
    u = k[0, 0] * pc[0] / -pc[2] + k[0, 2]
    assert abs(u - 128) < 5 and -pc[2] > 0


def test_ee_delta_moves_tool_along_command():
    env = OpenDrawerEnv(control_mode="ee_delta", config=TaskConfig(pose_x=(1.5, 1.5)))
    obs, _ = env.reset(seed=0)
    p0 = obs["tcp_pose"][:3].copy()
    for _ in range(5):
        obs, *_ = env.step(np.array([0, 0, 1.0, 0, 0, 0, 0]))
    for _ in range(5):
        obs, *_ = env.step(np.zeros(7))
    dp = obs["tcp_pose"][:3] - p0
    assert dp[2] > 0.06 and np.abs(dp[:2]).max() < 0.02


def test_ik_reaches_a_pose(env):
    m, sc = env.scene.model, env.scene
    d = mujoco.MjData(m)
    d.qpos[sc.arm_qpos] = robot.HOME_QPOS
    d.qpos[sc.obj_qpos] = m.jnt_range[sc.obj_joint][1] + 0.1  # the object's joint outside its range: not the IK's business
    target = np.array([0.8, 0.1, 0.35])  # wrist 0.52 m from the shoulder: reachable
    rot = tool_rotation(np.array([1.0, 0, -0.8]), np.array([0, 1.0, 0]))
    lim = robot.joint_limits()
    ik = ArmIK(m, sc.tcp_site, sc.arm_qpos, sc.arm_dof, lim.lower, lim.upper)
    q, pos_err, rot_err = ik.solve(d.qpos, target, rot, posture=robot.HOME_QPOS, iters=200)
    assert pos_err < 1e-3 and rot_err < 1e-2
    assert np.all(q >= lim.lower) and np.all(q <= lim.upper)
    d.qpos[sc.arm_qpos] = q
    mujoco.mj_kinematics(m, d)
    assert np.linalg.norm(d.site_xpos[sc.tcp_site] - target) < 1e-3  # the IK's own data agrees with a fresh FK


def test_ik_step_keeps_its_limits_and_the_objects_joint(env):
    """One QP: every arm joint moves at most max_step, stays inside its limits (a joint at
    its limit is not pushed past it), and no other dof moves."""
    m, sc = env.scene.model, env.scene
    lim = robot.joint_limits()
    ik = ArmIK(m, sc.tcp_site, sc.arm_qpos, sc.arm_dof, lim.lower, lim.upper)
    qpos = env.data.qpos.copy()
    qpos[sc.arm_qpos[0]] = lim.upper[0]  # joint 1 at its upper limit
    ik.configuration.update(qpos)
    start = ik.tool_pose()[0]
    far = start + np.array([0.0, 0.4, 0.2])
    dq = ik.step(qpos, far, None, posture=robot.HOME_QPOS, max_step=0.05)
    assert dq.shape == (7,) and np.abs(dq).max() <= 0.05 + 1e-9 and np.abs(dq).max() > 0.04
    assert qpos[sc.arm_qpos[0]] + dq[0] <= lim.upper[0] + 1e-9
    qpos[sc.arm_qpos] += dq
    ik.configuration.update(qpos)
    assert np.linalg.norm(ik.tool_pose()[0] - far) < np.linalg.norm(start - far) - 0.02
    # From outside a limit the QP is still feasible and moves the joint back in.
    qpos[sc.arm_qpos[0]] = lim.upper[0] + 0.03
    dq = ik.step(qpos, far, None, max_step=0.05)
    assert dq[0] <= -0.03 + 1e-9


def test_ee_delta_zero_action_holds_the_commanded_pose():
    """ee_delta moves the commanded tool pose (the joint targets' FK): a zero action leaves it
    where it is (only the posture task's null-space pull moves the joints), so the tool
    settles instead of drifting."""
    env = OpenDrawerEnv(control_mode="ee_delta", config=TaskConfig(pose_x=(1.5, 1.5)))
    env.reset(seed=1)

    def commanded_tool():
        q = env.data.qpos.copy()
        q[env.scene.arm_qpos] = env.joint_targets
        env.ik.configuration.update(q)
        return env.ik.tool_pose()

    p0, r0 = commanded_tool()
    for _ in range(5):
        env.step(np.zeros(7))
    p1, r1 = commanded_tool()
    assert np.linalg.norm(p1 - p0) < 1e-3 and np.abs(r1 - r0).max() < 1e-2
    assert np.linalg.norm(env.data.site_xpos[env.scene.tcp_site] - p1) < 5e-3
