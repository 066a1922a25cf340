"""Contract tests run on every registered env (dm_control / ManiSkill style)."""

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from csac_arm import ENV_IDS

ALL_IDS = sorted(ENV_IDS.values())


def rollout(env, seed, steps=15, action_seed=0):
    obs, _ = env.reset(seed=seed)
    rng = np.random.default_rng(action_seed)
    traj = [obs]
    for _ in range(steps):
        obs, reward, term, trunc, info = env.step(rng.uniform(-1, 1, env.action_space.shape))
        traj.append(obs)
        if term or trunc:
            break
    return traj


@pytest.mark.parametrize("env_id", ALL_IDS)
@pytest.mark.parametrize("obs_mode", ["state", "rgbd"])
def test_check_env_passes(env_id, obs_mode):
    env = gym.make(env_id, obs_mode=obs_mode)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
@pytest.mark.parametrize("control_mode", ["joint_delta", "ee_delta"])
def test_steps_finite_and_in_space(env_id, control_mode):
    env = gym.make(env_id, obs_mode="rgbd", control_mode=control_mode)
    assert env.action_space.shape == ((8,) if control_mode == "joint_delta" else (7,))
    for obs in rollout(env, seed=1, steps=10):
        assert env.observation_space.contains(obs), {k: (v.dtype, v.shape) for k, v in obs.items()}
        for value in obs.values():
            assert np.all(np.isfinite(value))
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_reward_terms_and_cost_channels(env_id):
    env = gym.make(env_id)
    env.reset(seed=2)
    rng = np.random.default_rng(0)
    for _ in range(5):
        _, reward, _, _, info = env.step(rng.uniform(-1, 1, 8))
        terms, w = info["reward_terms"], env.unwrapped.cfg.reward
        assert set(terms) == {"reach", "align", "goal", "vis", "grasp", "success"}
        expected = sum(getattr(w, k) * v for k, v in terms.items())
        assert reward == pytest.approx(expected)
        assert info["cost"] >= 0 and info["energy"] >= 0 and info["work"] >= 0
        assert info["cost"] == pytest.approx(env.unwrapped.cfg.energy_beta * info["energy"])
        assert 0 <= terms["reach"] <= 1 and -1 <= terms["align"] <= 1 and terms["grasp"] in (0.0, 0.5, 1.0)
    assert env.unwrapped.cfg.reward.grasp == (0.0 if "Valve" in env_id else 1.0)


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_cost_vanishes_when_arm_is_still(env_id):
    env = gym.make(env_id)
    env.reset(seed=3)
    for _ in range(30):
        _, _, _, _, info = env.step(np.zeros(8))
    assert info["cost"] < 1e-9


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_seeded_determinism(env_id):
    a = rollout(gym.make(env_id), seed=7)
    b = rollout(gym.make(env_id), seed=7)
    c = rollout(gym.make(env_id), seed=8)
    assert len(a) == len(b)
    for x, y in zip(a, b):
        for k in x:
            np.testing.assert_array_equal(x[k], y[k])
    assert not np.array_equal(a[0]["task"], c[0]["task"])


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_every_model_element_is_named(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    m = env.unwrapped.scene.model
    kinds = {mujoco.mjtObj.mjOBJ_BODY: m.nbody, mujoco.mjtObj.mjOBJ_JOINT: m.njnt, mujoco.mjtObj.mjOBJ_GEOM: m.ngeom,
             mujoco.mjtObj.mjOBJ_SITE: m.nsite, mujoco.mjtObj.mjOBJ_ACTUATOR: m.nu,
             mujoco.mjtObj.mjOBJ_CAMERA: m.ncam, mujoco.mjtObj.mjOBJ_LIGHT: m.nlight,
             mujoco.mjtObj.mjOBJ_EQUALITY: m.neq}
    for kind, n in kinds.items():
        start = 1 if kind == mujoco.mjtObj.mjOBJ_BODY else 0  # body 0 is the world
        for i in range(start, n):
            assert mujoco.mj_id2name(m, kind, i), f"unnamed {kind.name} {i}"


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_bad_actions_rejected(env_id):
    env = gym.make(env_id)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="NaN or inf"):
        env.step(np.array([0, 0, np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="inf"):
        env.step(np.array([0, 0, 0, np.inf, 0, 0, 0, 0]))
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(7))
    with pytest.raises(ValueError, match="numeric"):
        env.step(["a"] * 8)


def test_unknown_options_rejected():
    with pytest.raises(ValueError, match="obs_mode"):
        gym.make("csac_arm/OpenDoor-v0", obs_mode="pixels")
    with pytest.raises(ValueError, match="control_mode"):
        gym.make("csac_arm/OpenDoor-v0", control_mode="torque")
    with pytest.raises(ValueError, match="split"):
        gym.make("csac_arm/OpenDoor-v0", split="validation")
    with pytest.raises(ValueError, match="unknown task"):
        from csac_arm import make_env

        make_env("open-window")


def test_physics_blowup_truncates_with_error():
    env = gym.make("csac_arm/OpenDrawer-v0")
    obs, _ = env.reset(seed=0)
    env.unwrapped.data.qvel[:] = 1e12  # a state no integrator survives
    obs2, reward, term, trunc, info = env.step(np.zeros(8))
    assert trunc and not term
    assert "physics" in info["physics_error"]
    assert all(np.all(np.isfinite(v)) for v in obs2.values())
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(8))
    env.reset(seed=0)  # a fresh episode works again
    env.step(np.zeros(8))


def test_episode_truncates_at_max_steps():
    from csac_arm.common.config import TaskConfig
    from csac_arm.envs import OpenDoorEnv

    env = OpenDoorEnv(config=TaskConfig(max_steps=5))
    env.reset(seed=0)
    flags = [env.step(np.zeros(8))[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_segmentation_labels_object_parts(env_id):
    from csac_arm.envs.objects import PART_ID

    env = gym.make(env_id, obs_mode="rgbd")
    obs, _ = env.reset(seed=0)
    labels = set(np.unique(obs["seg"]).tolist())
    assert PART_ID["other"] in labels  # the gripper is always in view
    target = PART_ID[env.unwrapped.scene.obj.target_part]
    assert len(labels) >= 2 and (target in labels or PART_ID["door"] in labels or PART_ID["fixlink"] in labels)
    assert obs["depth"].min() > 0


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_state_observation_versions(env_id):
    # version 2 adds what the servos do and the tool-to-target vector; version 1 stays as it was
    env = gym.make(env_id).unwrapped
    obs, _ = env.reset(seed=3)
    for _ in range(3):
        obs, *_ = env.step(env.action_space.sample())
    sc, d = env.scene, env.data
    assert obs["task"].shape == (19,) and env.observation_space.contains(obs)
    np.testing.assert_allclose(obs["task"][-3:], env.target_point() - d.site_xpos[sc.tcp_site], atol=1e-6)
    np.testing.assert_allclose(obs["target_lead"], env.joint_targets - d.qpos[sc.arm_qpos], atol=1e-6)
    np.testing.assert_allclose(obs["qvel"], d.qvel[sc.arm_dof], atol=1e-6)
    assert np.abs(obs["qvel"]).max() > 0
    old = gym.make(env_id, obs_version=1).unwrapped
    o1, _ = old.reset(seed=3)
    assert sorted(o1) == ["gripper", "qpos", "task", "tcp_pose"] and o1["task"].shape == (16,)
    with pytest.raises(ValueError, match="obs_version"):
        gym.make(env_id, obs_version=4)
    new = gym.make(env_id, obs_version=3).unwrapped
    o3, _ = new.reset(seed=3)
    np.testing.assert_allclose(o3["task"][:19], obs_start(env_id, 3)["task"], atol=1e-6)
    assert o3["task"].shape == (21,) and new.observation_space.contains(o3)
    for _ in range(3):  # the depths are the episode's start's: rigid with the part
        o, *_ = new.step(new.action_space.sample())
        np.testing.assert_array_equal(o["task"][19:], o3["task"][19:])


def obs_start(env_id, seed):
    obs, _ = gym.make(env_id).unwrapped.reset(seed=seed)
    return obs


@pytest.mark.parametrize("task", ["open-drawer", "open-door"])
def test_grasp_depths_find_the_bar_and_the_face_behind_the_grasp_point(task):
    """Version 3's depths against the generator's own numbers: the site stands
    max(standoff, PAD_CLEARANCE) off the face, the bar's near surface standoff + radius."""
    from csac_arm.envs import make_env
    from csac_arm.envs.objects.handles import PAD_CLEARANCE

    env = make_env(task, obs_mode="state", split="sample-wide", obs_version=3)
    checked, close = 0, 0
    for seed in range(16):
        obs, _ = env.reset(seed=seed)
        p = env.unwrapped.scene.obj.params
        if p["handle_type"] not in ("bar", "u"):
            continue
        site_off = max(p["standoff"], PAD_CLEARANCE)
        np.testing.assert_allclose(obs["task"][19:], [site_off - p["standoff"] - p["radius"], site_off], atol=1e-4)
        checked, close = checked + 1, close + (p["standoff"] + p["radius"] < PAD_CLEARANCE)
    assert checked >= 6 and close >= 2  # both sides of the clearance rule were seen
