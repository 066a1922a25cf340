"""Task environments and their Gymnasium registration: the one registry of tasks.

``TASKS`` maps each task's short name to its env class; every other list of tasks (env
ids, the grid's and the CLI's choices, report and demo order) is derived from it.
"""

import functools

from .base import CONTROL_MODES, OBS_MODES, OBS_VERSION, ArmTaskEnv
from .observe import OBS_VERSIONS, TASK_STATE_DIM
from .open_door import OpenDoorEnv
from .open_drawer import OpenDrawerEnv
from .turn_valve import TurnValveEnv

TASKS = {"open-door": OpenDoorEnv, "open-drawer": OpenDrawerEnv, "turn-valve": TurnValveEnv}
TASK_NAMES = tuple(TASKS)
"""Short names of the tasks, in the paper's order."""
ENV_IDS = {task: f"csac_arm/{cls.__name__.removesuffix('Env')}-v0" for task, cls in TASKS.items()}
"""Gymnasium ids: csac_arm/OpenDoor-v0, csac_arm/OpenDrawer-v0, csac_arm/TurnValve-v0."""


def make_env(task: str, **kwargs) -> ArmTaskEnv:
    """Make a task env by its short name ('open-door', 'open-drawer', 'turn-valve')."""
    if task not in TASKS:
        raise ValueError(f"unknown task {task!r}; known: {list(TASK_NAMES)}")
    return TASKS[task](**kwargs)


@functools.lru_cache(maxsize=None)
def state_observation_space(task: str, obs_version: int = OBS_VERSION):
    """The 'state' observation space of ``task`` at ``obs_version``: what a state policy
    reads, e.g. a teacher beside a camera env (made once per task and version; read-only)."""
    return make_env(task, obs_mode="state", obs_version=obs_version).observation_space


def register_envs() -> None:
    import gymnasium as gym

    for task, env_id in ENV_IDS.items():
        if env_id not in gym.registry:
            cls = TASKS[task]
            gym.register(id=env_id, entry_point=f"{cls.__module__}:{cls.__name__}", max_episode_steps=None,
                         disable_env_checker=True)


__all__ = ["ArmTaskEnv", "CONTROL_MODES", "ENV_IDS", "OBS_MODES", "OBS_VERSION", "OBS_VERSIONS", "OpenDoorEnv",
           "OpenDrawerEnv", "TASKS", "TASK_NAMES", "TASK_STATE_DIM", "TurnValveEnv", "make_env", "register_envs",
           "state_observation_space"]
