"""Typed configuration of the task environments.

Every number that shapes an episode lives here, with its unit. Configs are plain
dataclasses so that a run can save them resolved (``dataclasses.asdict``) and a user
can override any field by keyword.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class RewardScales:
    """Weights of the reward terms (paper Eq. 34, Section 4.4 values)."""

    reach: float = 2.0
    """alpha_reach: weight of r_reach (tool point close to the target part)."""
    align: float = 20.0
    """alpha_align: weight of r_align (the part moves in its opening direction)."""
    goal: float = 10.0
    """alpha_goal: weight of r_goal (progress towards the target configuration)."""
    vis: float = 1.0
    """alpha_vis: weight of r_vis (target part inside the hand camera's view)."""
    grasp: float = 1.0
    """alpha_grasp: weight of r_grasp (finger pads in contact with the handle); 0 for TurnValve."""
    success: float | None = None
    """Weight of r_success (the success step and every step left in the episode, paid at this
    rate: success is absorbing). None: the largest reward one step can pay, the sum of the
    five weights above, so that no behaviour short of success (or past it) out-earns
    succeeding and every step sooner earns more."""

    def __post_init__(self) -> None:
        if self.success is None:  # derived: the best per-step reward of Eq. 34
            object.__setattr__(self, "success", self.reach + self.align + self.goal + self.vis + self.grasp)

    @property
    def shaping(self) -> dict[str, float]:
        """The five Eq. 34 weights by term name."""
        return dict(reach=self.reach, align=self.align, goal=self.goal, vis=self.vis, grasp=self.grasp)


@dataclass(frozen=True)
class TaskConfig:
    """Configuration shared by the three task environments."""

    max_steps: int = 100
    """Control steps per episode before truncation (the earlier work's 100)."""
    timestep: float = 0.002
    """Physics step in seconds (500 Hz)."""
    substeps: int = 25
    """Physics steps per control step (500 Hz / 20 Hz)."""
    energy_beta: float = 0.05
    """beta_eng of Eq. 35: cost c_t = beta * mean over substeps of ||qdot||^2 (rad^2/s^2)."""
    reward: RewardScales = field(default_factory=RewardScales)
    """Weights of the reward terms."""
    align_full_rate: float = 0.05
    """Progress per control step (fraction of the target motion) at which r_align saturates at 1."""
    reach_sharpness: float = 5.0
    """r_reach = 1 - tanh(reach_sharpness * distance in metres)."""
    success_fraction: float = 0.9
    """Doors and drawers: fraction of the target opening that counts as open."""
    valve_success_fraction: float = 0.5
    """Valves: fraction (q - q0) / (q_target - q0) of the target turn to pass."""
    static_lin_vel: float = 0.1
    """Doors and drawers: the moving link counts as static below this speed (m/s)."""
    static_ang_vel: float = 1.0
    """Doors and drawers: the moving link counts as static below this angular speed (rad/s)."""
    terminate_on_success: bool = True
    """End the episode (terminated=True) on the first successful step."""
    max_joint_delta: float = 0.05
    """joint_delta mode: an action of 1 moves a joint target by this many radians per step."""
    max_target_lead: float = 0.2
    """Joint targets are kept within this many radians of the measured joint position (no wind-up)."""
    ee_max_pos_delta: float = 0.02
    """ee_delta mode: an action of 1 moves the tool target by this many metres per step."""
    ee_max_rot_delta: float = 0.1
    """ee_delta mode: an action of 1 rotates the tool target by this many radians per step."""
    ik_damping: float = 1e-4
    """Levenberg-Marquardt damping of the IK's QP (``kinematics.ArmIK``: ee_delta mode, the
    oracle's plans and tracking): keeps the step bounded near singularities."""
    ik_orientation_cost: float = 0.3
    """Weight of the tool's orientation error (rad) against its position error (m) in the IK."""
    ik_posture_cost: float = 1e-2
    """Weight of the IK's posture task (the 7 arm joints towards a nominal configuration:
    the home pose in ee_delta mode, the planned one in the oracle). Light, so that it acts
    mostly in the tool task's null space; 0 turns it off."""
    arm_init_noise: float = 0.05
    """Uniform noise (rad) added to each joint of the home configuration at reset."""
    image_height: int = 144
    """Hand camera image height in pixels."""
    image_width: int = 256
    """Hand camera image width in pixels."""
    pose_x: tuple[float, float] | None = None
    """Range of the object's x on the table (m); None: the task's default."""
    pose_y: tuple[float, float] | None = None
    """Range of the object's y on the table (m); None: the task's default."""
    pose_yaw: tuple[float, float] | None = None
    """Range of the object's yaw about z (rad); None: the task's default."""
    render_height: int = 240
    """Third-person render height (render_mode='rgb_array')."""
    render_width: int = 320
    """Third-person render width (render_mode='rgb_array')."""

    def __post_init__(self) -> None:
        checks = {
            "max_steps": self.max_steps > 0,
            "timestep": self.timestep > 0,
            "substeps": self.substeps > 0,
            "energy_beta": self.energy_beta >= 0,
            "align_full_rate": self.align_full_rate > 0,
            "success_fraction": 0 < self.success_fraction <= 1,
            "valve_success_fraction": 0 < self.valve_success_fraction <= 1,
            "max_joint_delta": self.max_joint_delta > 0,
            "max_target_lead": self.max_target_lead > 0,
            "ee_max_pos_delta": self.ee_max_pos_delta > 0,
            "ee_max_rot_delta": self.ee_max_rot_delta > 0,
            "ik_damping": self.ik_damping > 0,
            "ik_orientation_cost": self.ik_orientation_cost > 0,
            "ik_posture_cost": self.ik_posture_cost >= 0,
            "arm_init_noise": self.arm_init_noise >= 0,
            "image_height": self.image_height > 0,
            "image_width": self.image_width > 0,
        }
        bad = [k for k, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"TaskConfig: invalid value for {', '.join(bad)}: "
                             + ", ".join(f"{k}={getattr(self, k)!r}" for k in bad))

    @property
    def control_dt(self) -> float:
        """Seconds per control step."""
        return self.timestep * self.substeps

    def replace(self, **changes) -> "TaskConfig":
        """A copy with some fields changed; unknown names raise ValueError."""
        names = {f.name for f in dataclasses.fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise ValueError(f"TaskConfig has no field(s) {unknown}; known: {sorted(names)}")
        if isinstance(changes.get("reward"), dict):
            changes["reward"] = RewardScales(**changes["reward"])
        return dataclasses.replace(self, **changes)
