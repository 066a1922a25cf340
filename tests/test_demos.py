"""Demonstration-seeded training: the demo file, the batch mix, reproducibility."""

import numpy as np
import pytest
import torch

from csac_arm.cli import main
from csac_arm.rl.agent import AgentConfig
from csac_arm.rl.buffer import ReplayBuffer
from csac_arm.rl.demos import load_demos, mixed_batch
from csac_arm.rl.trainer import Trainer, TrainConfig


@pytest.fixture(scope="module")
def demo_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("demos") / "drawer.npz"
    assert main(["demos", "--task", "open-drawer", "--episodes", "2", "--out", str(path)]) == 0
    return path


def test_demo_file_round_trips(demo_file):
    buf, meta = load_demos(demo_file, obs_dim=31, act_dim=8)
    assert meta["task"] == "open-drawer" and meta["episodes"] == 2
    assert buf.size > 40 and np.all(buf.cost[: buf.size] >= 0) and buf.done[: buf.size].sum() <= 2
    with pytest.raises(ValueError, match="the run needs"):
        load_demos(demo_file, obs_dim=30, act_dim=8)
    bad = demo_file.with_name("bad.npz")
    bad.write_bytes(b"junk")
    with pytest.raises(ValueError, match="corrupt"):
        load_demos(bad, 31, 8)


def test_batch_holds_the_demo_fraction():
    online, demos = ReplayBuffer(100, 3, 2), ReplayBuffer(100, 3, 2)
    for i in range(100):
        online.add((np.zeros(3), None, None), np.zeros(2), 0.0, 0.0, (np.zeros(3), None, None), False)
        demos.add((np.zeros(3), None, None), np.zeros(2), 1.0, 0.5, (np.zeros(3), None, None), False)
    b = mixed_batch(online, demos, 256, 0.5, np.random.default_rng(0))
    assert b.reward.shape == (256,) and b.reward.sum().item() == 128 and b.cost.sum().item() == 64
    assert mixed_batch(online, None, 64, 0.5, np.random.default_rng(0)).reward.sum().item() == 0


def test_seeded_run_with_demos_is_reproducible(demo_file, tmp_path):
    def run(out):
        cfg = TrainConfig(task="open-drawer", steps=200, start_steps=50, update_after=50, batch_size=64,
                          eval_every=0, checkpoint_every=1000, demos=str(demo_file), bc_steps=20,
                          agent=AgentConfig(method="csac", hidden=(64, 64)))
        t = Trainer(cfg, out, progress=False)
        t.train()
        return t

    a, b = run(tmp_path / "a"), run(tmp_path / "b")
    for x, y in zip(a.agent.actor.parameters(), b.agent.actor.parameters()):
        torch.testing.assert_close(x, y, rtol=0, atol=0)
    assert [r["ret"] for r in a.rows] == [r["ret"] for r in b.rows]
