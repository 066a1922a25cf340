"""OpenDrawer: pull the target drawer of a 1-3 drawer cabinet out by its target distance.

Target part: the target drawer's handle (bar, knob or U); its grasp site is the reach target.
Joint: prismatic, q = 0 closed, target in [0.16, 0.22] m per instance.
Success: q >= 0.9 * target with the drawer static (speed < 0.1 m/s).
Reward weights: the paper's (2, 20, 10, 1, 1).
"""

from .base import ArmTaskEnv


class OpenDrawerEnv(ArmTaskEnv):
    default_energy_beta = 0.064  # calibrated: results/calibration/beta.json
    category = "drawer"
    pose_x = (0.88, 0.96)
    pose_y = (-0.08, 0.08)
    pose_yaw = (-0.2, 0.2)
