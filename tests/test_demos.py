"""Demonstration-seeded training: the demo file, the batch mix, reproducibility."""

import numpy as np
import pytest
import torch

from csac_arm.cli import main
from csac_arm.rl.agent import AgentConfig
from csac_arm.rl.buffer import ReplayBuffer
from csac_arm.rl.config import TrainConfig
from csac_arm.rl.demos import load_demos, mixed_batch
from csac_arm.rl.trainer import Trainer


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "drawer.npz"
    assert main(["demos", "--task", "open-drawer", "--episodes", "2", "--out", str(path)]) == 0
    return path


def test_demo_file_round_trips(demo_file):
    buf, meta = load_demos(demo_file, obs_dim=48, act_dim=8)
    assert meta["task"] == "open-drawer" and meta["episodes"] == 2
    assert buf.size > 40 and np.all(buf.cost[: buf.size] >= 0) and buf.done[: buf.size].sum() <= 2
    with pytest.raises(ValueError, match="the run needs"):
        load_demos(demo_file, obs_dim=31, act_dim=8)
    bad = demo_file.with_name("bad.npz")
    bad.write_bytes(b"junk")
    with pytest.raises(ValueError, match="corrupt"):
        load_demos(bad, 48, 8)


def test_batch_holds_the_demo_fraction():
    online, demos = ReplayBuffer(100, 3, 2), ReplayBuffer(100, 3, 2)
    for _ in range(100):
        online.add((np.zeros(3), None, None), np.zeros(2), 0.0, 0.0, (np.zeros(3), None, None), False)
        demos.add((np.zeros(3), None, None), np.zeros(2), 1.0, 0.5, (np.zeros(3), None, None), False)
    b = mixed_batch(online, demos, 256, 0.5, np.random.default_rng(0))
    assert b.reward.shape == (256,) and b.reward.sum().item() == 128 and b.cost.sum().item() == 64
    assert mixed_batch(online, None, 64, 0.5, np.random.default_rng(0)).reward.sum().item() == 0


def test_seeded_run_with_demos_is_reproducible(demo_file, tmp_path):
    def run(out):
        cfg = TrainConfig(task="open-drawer", steps=200, start_steps=50, update_after=50, batch_size=64,
                          eval_every=0, checkpoint_every=1000, demos=str(demo_file), bc_steps=20, critic_warmup=10,
                          agent=AgentConfig(method="csac", hidden=(64, 64), bc_weight=1.0))
        t = Trainer(cfg, out, progress=False)
        t.train()
        return t

    a, b = run(tmp_path / "a"), run(tmp_path / "b")
    for x, y in zip(a.agent.actor.parameters(), b.agent.actor.parameters()):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert [r["ret"] for r in a.rows] == [r["ret"] for r in b.rows]


def test_bc_raises_the_demo_likelihood_and_warmup_leaves_the_actor(demo_file):
    from csac_arm.rl.agent import Agent
    from csac_arm.rl.bc import behaviour_cloning

    demos, _ = load_demos(demo_file, 48, 8)
    agent = Agent(48, 8, AgentConfig(method="csac", hidden=(64, 64)))
    rng = np.random.default_rng(0)
    b = demos.sample(demos.size, rng)
    before = agent.actor.log_prob(b.obs, b.act).mean().item()
    behaviour_cloning(agent, demos, 200, 64, rng)
    after = agent.actor.log_prob(b.obs, b.act).mean().item()
    assert after > before + 1.0
    actor = [p.detach().clone() for p in agent.actor.parameters()]
    critic = [p.detach().clone() for p in agent.critic.parameters()]
    out = agent.update(demos.sample(64, rng), 0, actor=False)
    assert set(out) == {"loss_reward_critic", "loss_cost_critic"}
    assert all(torch.equal(x, y) for x, y in zip(actor, agent.actor.parameters()))
    assert not all(torch.equal(x, y) for x, y in zip(critic, agent.critic.parameters()))


def test_bc_options_need_demos_and_demos_must_match_the_energy_scale(demo_file, tmp_path):
    import json

    with pytest.raises(ValueError, match="need a demonstration file"):
        TrainConfig(task="open-drawer", bc_steps=10)
    d = dict(np.load(demo_file))
    meta = json.loads(str(d.pop("meta")))
    meta["energy_beta"] = 0.5
    other = tmp_path / "other_beta.npz"
    np.savez(other, **d, meta=json.dumps(meta))
    with pytest.raises(ValueError, match="energy_beta"):
        Trainer(TrainConfig(task="open-drawer", steps=10, eval_every=0, demos=str(other)), tmp_path / "r",
                progress=False)


def test_vector_collection_runs_logs_and_resumes(tmp_path):
    cfg = TrainConfig(task="open-drawer", steps=330, start_steps=60, update_after=60, batch_size=32, eval_every=0,
                      checkpoint_every=100, num_envs=3, train_split="sample", agent=AgentConfig(hidden=(32, 32)))
    t = Trainer(cfg, tmp_path / "v", progress=False)
    res = t.train()
    assert res["step"] == 330 and t.buffer.size == 330
    lens = [r["ep_len"] for r in res["rows"] if r["kind"] == "train"]  # 3 envs x 110 steps: 3 episodes ended
    assert len(lens) == 3 and all(n <= 100 for n in lens)
    again = Trainer(cfg, tmp_path / "v", progress=False)
    assert again.step == 330 and again.train()["step"] == 330
    with pytest.raises(ValueError, match="num_envs"):
        TrainConfig(num_envs=0)
    with pytest.raises(ValueError, match="train_split"):
        TrainConfig(train_split="test")
