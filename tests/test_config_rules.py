"""Rules that follow from other config fields are resolved by the configs themselves, the
same way for the CLI, the grid and direct use."""

import json

import numpy as np
import pytest
import torch

from csac_arm.envs import TASK_NAMES
from csac_arm.experiments.grid import experiment_from_dict, run_trial, trial_dir
from csac_arm.rl.config import PAPER_BUDGET, PAPER_BUDGET_FRACTIONS, AgentConfig, TrainConfig, train_config_from_dict


def test_point_observations_get_a_trained_encoder_and_flat_ones_none():
    assert TrainConfig(obs="points-gt").agent.encoder == "shared"
    assert TrainConfig(obs="points").agent.encoder == "shared"
    for obs in ("state", "points-gt-frozen", "points-frozen"):
        assert TrainConfig(obs=obs).agent.encoder == "none"
    with pytest.raises(ValueError, match="ignore the points"):
        TrainConfig(obs="points-gt", agent=AgentConfig(encoder="none"))
    with pytest.raises(ValueError, match="needs point-cloud observations"):
        TrainConfig(obs="state", agent=AgentConfig(encoder="shared"))
    assert TrainConfig(obs="points", agent=AgentConfig(point_centroids=True)).agent.point_centroids
    for obs in ("state", "points-frozen"):
        with pytest.raises(ValueError, match="point_centroids needs point-cloud"):
            TrainConfig(obs=obs, agent=AgentConfig(point_centroids=True))


def test_demos_start_at_once_and_the_budget_defaults_to_the_papers():
    assert (TrainConfig().start_steps, TrainConfig().update_after) == (2000, 1000)
    assert (TrainConfig(demos="d.npz").start_steps, TrainConfig(demos="d.npz").update_after) == (0, 0)
    assert TrainConfig(demos="d.npz", start_steps=5).start_steps == 5  # an explicit value wins
    assert AgentConfig().budget == PAPER_BUDGET
    assert AgentConfig(budget_in_fractions=True).budget == PAPER_BUDGET_FRACTIONS


def test_grid_trial_configs_follow_the_same_rules():
    exp = experiment_from_dict(dict(name="x", tasks=["open-drawer"], methods=["csac"], inits=["demo", "scratch"],
                                    seeds=[0], train=dict(obs="points-gt", steps=10)))
    demo = exp.train_config("open-drawer", "csac", "demo", 0, demos="d.npz")
    scratch = exp.train_config("open-drawer", "csac", "scratch", 0, demos=None)
    assert demo.agent.encoder == scratch.agent.encoder == "shared"
    assert (demo.start_steps, scratch.start_steps, scratch.update_after) == (0, 2000, 1000)


def test_grid_trial_with_point_clouds_trains_a_pointnet(tmp_path):
    """The silent bug this guards: a grid trial with obs 'points-gt' once built an agent
    without an encoder, which trained on proprioception alone."""
    exp = experiment_from_dict(dict(
        name="pts", tasks=["open-drawer"], methods=["csac"], inits=["scratch"], seeds=[0], eval_episodes=1,
        train=dict(obs="points-gt", steps=48, batch_size=16, eval_every=0, checkpoint_every=1000, buffer_size=100),
        scratch=dict(start_steps=16, update_after=16), agent=dict(hidden=[16, 16])))
    run_trial(exp, tmp_path, "open-drawer", "csac", "scratch", 0)
    out = trial_dir(tmp_path, "open-drawer", "csac", "scratch", 0)
    state = torch.load(out / "checkpoint.pt", weights_only=False)
    enc, target = state["agent"]["encoder"], state["agent"]["encoder_target"]
    assert enc is not None
    # The target starts as a copy and follows the online encoder by Polyak averaging: it
    # differs only if the critic loss moved the encoder's weights.
    moved = [k for k in enc if not torch.equal(enc[k], target[k])]
    assert moved and any(k.startswith("shared.") for k in moved), moved
    assert json.loads((out / "config.json").read_text())["config"]["agent"]["encoder"] == "shared"


def test_observation_version_of_new_and_saved_runs():
    assert TrainConfig().obs_version == 2
    assert train_config_from_dict({}, saved=True).obs_version == 1  # saved before the field: version 1
    assert train_config_from_dict({"obs_version": 2}, saved=True).obs_version == 2


@pytest.mark.parametrize("task", TASK_NAMES)
def test_shipped_policy_sees_the_observation_it_was_trained_on(task):
    from csac_arm.rl.checkpoint import load_agent
    from csac_arm.rl.env_factory import make_env_for
    from csac_arm.rl.export import POLICIES_DIR
    from csac_arm.rl.rollout import evaluate_policy

    cfg, agent = load_agent(POLICIES_DIR / f"{task}.pt")
    res = evaluate_policy(agent, make_env_for(cfg, "test"), None, episodes=1)
    assert 0 <= res["success_rate"] <= 1 and np.isfinite(res["energy"]) and res["energy"] > 0


def test_validation_follows_the_training_distribution():
    from csac_arm.rl.config import TrainConfig

    assert TrainConfig(train_split="sample").val_split == "sample"
    assert TrainConfig(train_split="sample-wide").val_split == "sample-wide"
    TrainConfig(train_split="sample-wide", eval_split="sample-wide", keep_best=True, eval_every=10)
    with pytest.raises(ValueError, match="eval_split 'sample-wide'"):  # selection on the other distribution
        TrainConfig(train_split="sample-wide", eval_split="sample", keep_best=True, eval_every=10)
    with pytest.raises(ValueError, match="train_split"):
        TrainConfig(train_split="test")


def test_train_splits_are_the_object_splits_but_the_test_ids():
    # config.py stays free of the env's imports, so it lists them again: the lists must agree
    from csac_arm.envs.objects import SPLITS
    from csac_arm.rl.config import TRAIN_SPLITS

    assert set(TRAIN_SPLITS) == set(SPLITS) - {"test"}
