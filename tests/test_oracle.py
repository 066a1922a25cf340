"""The scripted oracle solves held-out instances (the tasks are solvable)."""

import pytest

from csac_arm import make_env
from csac_arm.envs.oracle import ScriptedOracle
from csac_arm.rl.rollout import run_episode

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("task, need", [("open-door", 4), ("open-drawer", 4), ("turn-valve", 3)])
def test_oracle_solves_heldout_instances(task, need):
    env = make_env(task, split="test")
    results = [run_episode(env, ScriptedOracle(), seed=100 + s) for s in range(5)]
    assert sum(r.success for r in results) >= need, [(r.object, r.progress) for r in results]
    for r in results:
        assert r.physics_error is None
        if r.success:
            assert r.steps_to_success <= 100 and r.energy > 0


@pytest.mark.parametrize("task", ["open-door", "open-drawer", "turn-valve"])
def test_oracle_in_ee_delta_mode(task):
    # Through the mink IK (issue 15) the oracle solves every task in ee_delta too; with the
    # old one-step DLS it got 10-24 % of doors.
    env = make_env(task, split="test", control_mode="ee_delta")
    results = [run_episode(env, ScriptedOracle(), seed=200 + s) for s in range(5)]
    assert sum(r.success for r in results) >= 4, [(r.object, r.progress) for r in results]


@pytest.mark.parametrize("task,split", [("open-door", "sample-wide"), ("open-drawer", "sample-wide"),
                                        ("open-drawer", "sample-wider"), ("open-door", "sample-wider"),
                                        ("open-door", "sample-wider-low")])
def test_oracle_solves_the_wide_objects(task, split):
    # The wide split (handles 1.2-7.5 cm off their face, other proportions and damping)
    # stays solvable: measured 88 % (door) and 95 % (drawer), 40 episodes each from seed 50000;
    # the wider drawers (bars without posts, bare fronts) 95 %, 20 episodes from seed 0; the wider
    # doors (levers, stiff hinges besides) 92 %, 40 episodes from seed 0, and with lower handles 88 %.
    env = make_env(task, split=split)
    results = [run_episode(env, ScriptedOracle(), seed=300 + s) for s in range(5)]
    assert all(r.object.split("-", 1)[1].rsplit("-", 1)[0] == split.removeprefix("sample-") for r in results)
    assert sum(r.success for r in results) >= 3, [(r.object, r.progress) for r in results]
