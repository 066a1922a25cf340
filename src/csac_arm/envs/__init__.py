"""Task environments and their Gymnasium registration."""

from .base import CONTROL_MODES, OBS_MODES, ArmTaskEnv
from .open_door import OpenDoorEnv
from .open_drawer import OpenDrawerEnv
from .turn_valve import TurnValveEnv

TASKS = {"open-door": OpenDoorEnv, "open-drawer": OpenDrawerEnv, "turn-valve": TurnValveEnv}
ENV_IDS = {"open-door": "csac_arm/OpenDoor-v0", "open-drawer": "csac_arm/OpenDrawer-v0",
           "turn-valve": "csac_arm/TurnValve-v0"}


def make_env(task: str, **kwargs) -> ArmTaskEnv:
    """Make a task env by its short name ('open-door', 'open-drawer', 'turn-valve')."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known: {sorted(TASKS)}")
    return TASKS[task](**kwargs)


def register_envs() -> None:
    import gymnasium as gym

    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            cls = TASKS[task]
            gym.register(id=env_id, entry_point=f"{cls.__module__}:{cls.__name__}", max_episode_steps=None,
                         disable_env_checker=True)


__all__ = ["ArmTaskEnv", "CONTROL_MODES", "ENV_IDS", "OBS_MODES", "OpenDoorEnv", "OpenDrawerEnv", "TASKS",
           "TurnValveEnv", "make_env", "register_envs"]
