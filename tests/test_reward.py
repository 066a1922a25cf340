"""The reward agrees with the success rule: on fixed seeds of every task, succeeding earns
more than any scripted failure, and succeeding sooner earns more (issue: learned policies
that hovered short of success or swung the door on past its target)."""

import numpy as np
import pytest

from csac_arm import make_env
from csac_arm.envs.oracle import ScriptedOracle
from csac_arm.rl.rollout import run_episode

pytestmark = pytest.mark.slow


class Late:
    """The oracle slowed down: it holds still for ``k`` steps, then starts."""

    def __init__(self, k: int = 15):
        self.oracle, self.k = ScriptedOracle(), k

    def reset(self, env):
        self.oracle.reset(env)
        self.t, self.n = 0, env.action_space.shape[0]

    def act(self, obs):
        self.t += 1
        return np.zeros(self.n, np.float32) if self.t <= self.k else self.oracle.act(obs)


class OverOpener(ScriptedOracle):
    """Grasps and operates like the oracle, but never stops at the target: it keeps pulling
    towards three times the target motion."""

    def __init__(self):
        super().__init__(goal_margin=3.0)

    def act(self, obs=None):
        a = super().act(obs)
        if self.phase == "hold":  # where the oracle would stop and let the part settle
            self.phase = "operate"
            return self._operate()
        return a


class Idle:
    def reset(self, env):
        self.n = env.action_space.shape[0]

    def act(self, obs):
        return np.zeros(self.n, np.float32)


SHORT_OF_SUCCESS = {"open-door": 0.8, "open-drawer": 0.6, "turn-valve": 0.3}
"""Progress at which the stopping-short oracle holds (success: 0.9, 0.9 and past 0.5;
drawers coast, so theirs stops earlier)."""


@pytest.mark.parametrize("task", ["open-door", "open-drawer", "turn-valve"])
@pytest.mark.parametrize("seed", [300, 301])
def test_return_orders_success_above_every_failure(task, seed):
    env = make_env(task, split="test")
    run = lambda policy: run_episode(env, policy, seed=seed)  # noqa: E731
    oracle, late, idle = run(ScriptedOracle()), run(Late()), run(Idle())
    short = run(ScriptedOracle(hold_at=SHORT_OF_SUCCESS[task]))
    assert oracle.success and late.success and not short.success and not idle.success
    assert late.steps_to_success > oracle.steps_to_success
    assert oracle.ret > late.ret > short.ret > idle.ret, (oracle.ret, late.ret, short.ret, idle.ret)
    assert oracle.ret - short.ret > 0.2 * oracle.ret  # by a margin, not a rounding error
    if task != "turn-valve":  # a valve succeeds the moment it passes half its turn: nothing to overshoot
        over = run(OverOpener())
        assert over.ret < oracle.ret, (over.ret, oracle.ret, over.progress)
        if not over.success:
            assert over.ret < late.ret
