"""OpenDoor: pull a hinged cabinet door open to its target angle.

Target part: the door's handle (bar, knob or U); its grasp site is the reach target.
Joint: revolute, q = 0 closed, target in [0.75, 1.0] rad per instance.
Success: q >= 0.9 * target with the door static (handle speed < 0.1 m/s, < 1 rad/s).
Reward weights: the paper's (2, 20, 10, 1, 1).
"""

from .base import ArmTaskEnv


class OpenDoorEnv(ArmTaskEnv):
    default_energy_beta = 0.046  # calibrated: results/calibration/beta.json
    category = "door"
    pose_x = (0.86, 0.94)
    pose_y = (-0.08, 0.08)
    pose_yaw = (-0.2, 0.2)
