"""CSAC fine-tuning of a camera policy on its own camera estimate (``csac-arm finetune``):
the agent sees the state observation with the estimate as its task state, starts from the
teacher run's actor and critics, and the result is an estimated-state policy file again."""

from dataclasses import asdict, replace

import numpy as np
import pytest
import torch

from csac_arm.rl.checkpoint import load_agent, save_checkpoint
from csac_arm.rl.config import TrainConfig
from csac_arm.rl.export import POLICIES_DIR

CAMERA = POLICIES_DIR / "open-drawer-points.pt"


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory, camera_drawer_teacher):
    """A run checkpoint of the camera drawer's teacher: its actor, critics of its own (the
    policy file has none) and a multiplier value that is not the default."""
    cfg, agent = load_agent(camera_drawer_teacher)
    torch.manual_seed(0)
    agent.multiplier.value = 7.5
    path = tmp_path_factory.mktemp("teacher") / "checkpoint.pt"
    save_checkpoint(path, dict(config=asdict(cfg), agent=agent.state_dict()))
    return path, cfg, agent


def test_finetune_config_reads_the_camera_and_the_teachers_algorithm(teacher_run):
    from csac_arm.rl.finetune import final_theta, finetune_config

    path, tcfg, _ = teacher_run
    cfg = finetune_config(CAMERA, path, steps=500)
    assert cfg.obs == "points" and cfg.command and cfg.segmenter == "segmenter-rgbd.pt" and cfg.estimator == str(CAMERA)
    assert cfg.agent.encoder == "none"  # the agent reads the state observation, not the points
    assert cfg.agent.budget == ((0, final_theta(tcfg)),) and final_theta(tcfg) == pytest.approx(tcfg.agent.budget[-1][1])
    assert cfg.keep_best and cfg.eval_split == cfg.val_split and cfg.init_critics
    assert finetune_config(CAMERA, path, theta=0.03).agent.budget == ((0, 0.03),)


def test_a_camera_env_with_an_estimator_shows_the_state_observation(teacher_run):
    from csac_arm.envs import make_env
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.finetune import finetune_config

    cfg = finetune_config(CAMERA, teacher_run[0])
    env = make_env_for(cfg, "test")
    obs, _ = env.reset(seed=3)
    state_space = make_env("open-drawer", obs_mode="state").observation_space
    assert sorted(obs) == sorted(state_space.spaces) and "points" not in obs
    truth = env.unwrapped.task_state(2)
    # the camera's estimate, not the simulator's task state, within a few centimetres
    assert not np.allclose(obs["task"], truth) and np.linalg.norm(obs["task"][:3] - truth[:3]) < 0.1
    np.testing.assert_allclose(obs["qpos"], env.unwrapped.state_observation()["qpos"])


def test_finetune_starts_from_the_teachers_values_and_writes_a_camera_policy(teacher_run, tmp_path):
    from csac_arm.rl.estimate import load_estimated_policy
    from csac_arm.rl.finetune import compose, finetune_config
    from csac_arm.rl.trainer import Trainer

    path, _, teacher = teacher_run
    cfg = finetune_config(CAMERA, path, steps=90, eval_every=45, eval_episodes=1, update_after=30,
                          actor_update_after=60)
    tr = Trainer(cfg, tmp_path, progress=False)
    tr._warm_start()
    for a, b in zip(tr.agent.critic.parameters(), teacher.critic.parameters()):
        torch.testing.assert_close(a, b)
    assert tr.agent.lam == pytest.approx(7.5) and tr.agent.alpha == pytest.approx(teacher.alpha)
    tr.train()
    evals = [r for r in tr.rows if r["kind"] == "eval"]
    assert [r["step"] for r in evals][0] == 0 and len(evals) >= 2
    compose(tmp_path, CAMERA, tmp_path / "policy.pt")
    cam_cfg, policy = load_estimated_policy(tmp_path / "policy.pt")
    assert cam_cfg.obs == "points" and not cam_cfg.estimator  # a camera policy file like any other
    best = load_agent(tmp_path / "best.pt")[1]
    for a, b in zip(policy.teacher.actor.parameters(), best.actor.parameters()):
        torch.testing.assert_close(a, b)


def test_finetune_errors_name_the_problem(teacher_run, tmp_path, camera_drawer_teacher):
    from csac_arm.rl.estimate import load_estimator
    from csac_arm.rl.finetune import finetune_config

    path = teacher_run[0]
    with pytest.raises(ValueError, match="needs obs 'points'"):
        TrainConfig(task="open-drawer", estimator=str(CAMERA))
    with pytest.raises(ValueError, match="init_critics"):
        TrainConfig(task="open-drawer", init_critics=True)
    with pytest.raises(ValueError, match="fitted on other observations"):
        load_estimator(CAMERA, TrainConfig(task="open-drawer", obs="points-gt"))
    with pytest.raises(ValueError, match="not an estimated-state policy"):
        finetune_config(POLICIES_DIR / "open-drawer.pt", path)
    other = tmp_path / "other.pt"
    tcfg, agent = load_agent(camera_drawer_teacher)
    with torch.no_grad():
        agent.actor.mean.bias += 1.0
    save_checkpoint(other, dict(config=asdict(tcfg), agent=agent.state_dict()))
    with pytest.raises(ValueError, match="not the teacher"):
        finetune_config(CAMERA, other)
    from csac_arm.rl.trainer import Trainer

    cfg = replace(finetune_config(CAMERA, path, steps=10), init_policy=str(camera_drawer_teacher))
    with pytest.raises(ValueError, match="holds an actor only"):
        Trainer(cfg, tmp_path / "run", progress=False)._warm_start()
