"""DAgger: the teacher labels the student's states; the student is a policy file that
evaluate, demo and `train --init-policy` read; its transitions are a demonstration file."""

import json

import numpy as np
import pytest
import torch

from csac_arm.cli import main
from csac_arm.envs import make_env
from csac_arm.envs.oracle import ScriptedOracle
from csac_arm.rl.checkpoint import load_agent
from csac_arm.rl.config import AgentConfig, TrainConfig
from csac_arm.rl.demos import load_demos
from csac_arm.rl.rollout import evaluate
from csac_arm.rl.trainer import Trainer

pytestmark = pytest.mark.slow


def test_oracle_reading_its_phase_from_the_state_still_solves_the_tasks():
    for task in ("open-door", "open-drawer"):
        res = evaluate(ScriptedOracle(phase_from_state=True), make_env(task, split="sample"), 4, seed=50_000)
        assert res["success_rate"] >= 0.75, (task, res)


def test_dagger_writes_a_policy_that_starts_a_training_run(tmp_path):
    out = tmp_path / "dag"
    assert main(["dagger", "--task", "open-drawer", "--iterations", "2", "--episodes", "2", "--val-episodes", "1",
                 "--out", str(out)]) == 0
    hist = json.loads((out / "dagger.json").read_text())["history"]
    assert [h["iteration"] for h in hist] == [0, 1] and hist[1]["samples"] > hist[0]["samples"] > 0
    cfg, agent = load_agent(out / "policy.pt")
    demos, meta = load_demos(out / "demos.npz", agent.obs_dim, agent.act_dim)
    assert demos.size == hist[-1]["samples"] and meta["source"] == "dagger"
    run = TrainConfig(task="open-drawer", steps=110, batch_size=16, eval_every=0, checkpoint_every=1000,
                      init_policy=str(out / "policy.pt"), demos=str(out / "demos.npz"), actor_update_after=1000,
                      train_split="sample", agent=AgentConfig())
    trainer = Trainer(run, tmp_path / "run", progress=False)
    trainer.train()
    # actor_update_after: the critics learned, the loaded actor was held
    for a, b in zip(trainer.agent.actor.parameters(), agent.actor.parameters()):
        torch.testing.assert_close(a, b, rtol=0, atol=0)
    assert trainer.rows and np.isfinite(trainer.rows[-1]["loss_reward_critic"])
