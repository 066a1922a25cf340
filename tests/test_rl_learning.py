"""The algorithms learn and constrain: SAC on Pendulum, the Lagrangian on a CMDP whose
constrained optimum is known in closed form."""

import numpy as np
import pytest
import torch

from csac_arm.rl.agent import Agent, AgentConfig
from csac_arm.rl.buffer import ReplayBuffer
from csac_arm.rl.config import TrainConfig
from csac_arm.rl.toy import TradeoffCMDP
from csac_arm.rl.trainer import Trainer

pytestmark = pytest.mark.slow


def run_toy(theta: float, multiplier: str, steps: int = 3000, seed: int = 0):
    torch.manual_seed(seed)
    torch.set_num_threads(1)  # 64-wide nets: threads only add overhead
    rng = np.random.default_rng(seed)
    env = TradeoffCMDP()
    cfg = AgentConfig(method="csac", budget=((0, theta),), multiplier=multiplier, lambda_lr=0.02,
                      pid_gains=(0.5, 0.02, 0.0), hidden=(64, 64), init_alpha=0.05, target_entropy=-3.0)
    agent = Agent(1, 1, cfg)
    buf = ReplayBuffer(500, 1, 1)  # small: the minibatch cost follows the current policy
    obs, _ = env.reset(seed=seed)
    costs, rets, lams = [], [], []
    for step in range(steps):
        a = rng.uniform(-1, 1, 1) if step < 200 else agent.act(obs)
        nxt, r, term, trunc, info = env.step(a)
        buf.add((obs, None, None), a, r, info["cost"], (nxt, None, None), term)
        if step >= 200:
            agent.update(buf.sample(64, rng), step)
        costs.append(info["cost"])
        rets.append(r)
        lams.append(agent.lam)
    return np.mean(costs[-800:]), np.mean(rets[-800:]), np.array(lams)


@pytest.mark.parametrize("multiplier", ["dual", "pid"])
def test_lagrangian_meets_budget_at_constrained_optimum(multiplier):
    theta = 0.25
    cost, ret, lams = run_toy(theta, multiplier)
    assert abs(cost - theta) <= 0.1 * theta, (cost, ret)
    assert abs(ret - TradeoffCMDP.optimum(theta)) < 0.08, (cost, ret)
    assert lams[-1] > 0.1


@pytest.mark.parametrize("multiplier", ["dual", "pid"])
def test_slack_budget_drives_lambda_to_zero(multiplier):
    cost, ret, lams = run_toy(theta=2.0, multiplier=multiplier, steps=2000)
    assert lams[-1] == pytest.approx(0.0, abs=1e-6)
    assert ret > 0.85  # unconstrained optimum is 1


def test_sac_learns_pendulum(tmp_path):
    cfg = TrainConfig(task="Pendulum-v1", steps=15_000, start_steps=1000, update_after=1000, eval_every=0,
                      checkpoint_every=100_000, save_buffer=False, agent=AgentConfig(method="sac"))
    trainer = Trainer(cfg, tmp_path / "pendulum", progress=False)
    trainer.train()
    from csac_arm.rl.rollout import evaluate_policy

    res = evaluate_policy(trainer.agent, trainer.env, trainer.adapt, episodes=10, seed=123)
    assert res["ret"] >= -250, res
