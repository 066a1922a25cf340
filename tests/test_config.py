
import pytest

from csac_arm.common.config import RewardScales, TaskConfig
from csac_arm.envs import OpenDoorEnv, TurnValveEnv


def test_defaults_are_the_papers():
    cfg = TaskConfig()
    assert tuple(cfg.reward.shaping.values()) == (2.0, 20.0, 10.0, 1.0, 1.0)  # Eq. 34's five weights
    assert cfg.reward.success == 34.0  # derived: the most one step can pay
    assert cfg.max_steps == 100 and cfg.control_dt == pytest.approx(0.05)
    assert TurnValveEnv().cfg.reward.grasp == 0.0 and OpenDoorEnv().cfg.reward.grasp == 1.0


@pytest.mark.parametrize("field, value", [("max_steps", 0), ("energy_beta", -1.0), ("success_fraction", 1.5),
                                          ("substeps", 0), ("ik_damping", 0.0)])
def test_impossible_config_rejected(field, value):
    with pytest.raises(ValueError, match=field):
        TaskConfig(**{field: value})


def test_replace_checks_names_and_accepts_reward_dict():
    cfg = TaskConfig().replace(energy_beta=0.1, reward={"grasp": 0.0})
    assert cfg.energy_beta == 0.1 and cfg.reward == RewardScales(grasp=0.0)
    with pytest.raises(ValueError, match="no field"):
        TaskConfig().replace(energy_scale=1.0)
    with pytest.raises(ValueError, match="TaskConfig"):
        OpenDoorEnv(config={"max_steps": 10})
