"""TurnValve: turn a hand-wheel or lever valve by its target angle.

Target part: the switchlink (rim or lever); its grasp site (a free stretch of the rim,
or the lever's outer part) is the reach target. Joint: revolute about the pipe's axis,
q0 drawn at reset; target turn in [pi/2, 2 pi/3] rad per instance.
Success: (q - q0) / turn > valve_success_fraction (0.5, the earlier work's rule).
Reward weights: the paper's with alpha_grasp = 0 (no grasping phase is required).
"""

from ..common.config import RewardScales
from .base import ArmTaskEnv


class TurnValveEnv(ArmTaskEnv):
    default_energy_beta = 0.04  # calibrated: results/calibration/beta.json
    category = "valve"
    default_reward = RewardScales(grasp=0.0)
    pose_x = (0.80, 0.88)
    pose_y = (-0.08, 0.08)
    pose_yaw = (-0.25, 0.25)
