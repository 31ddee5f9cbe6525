"""7Bot reach (the paper's task): bring the six arm joints to a target joint configuration.

State: the seven joint positions (rad) followed by the six target angles, so a policy that
reads only the state sees the target; the goal vector carries the target too. Success: every
arm joint within `tolerance_rad` of the target. Reward: sparse (success - 1) or dense (minus
the largest joint error, in rad).
"""

from __future__ import annotations

import numpy as np

from myoe_robot_interface.hardware.backend import HardwareTask, JointReading, sparse_reward
from myoe_robot_interface.hardware.safety import JointLimits

REWARDS = ("sparse", "dense")


class ReachTask(HardwareTask):
    """`target` for the first `len(target)` joints; `target_noise_rad` redraws it per episode
    (uniform, within the limits) around the given one."""

    def __init__(self, limits: JointLimits, target: list[float], tolerance_rad: float = 0.087,
                 target_noise_rad: float = 0.0, reward_type: str = "sparse",
                 name: str = "reach") -> None:
        if reward_type not in REWARDS:
            raise ValueError(f"reward_type must be one of {REWARDS}, got {reward_type!r}")
        if not tolerance_rad > 0 or target_noise_rad < 0:
            raise ValueError("tolerance_rad must be positive and target_noise_rad not negative")
        n = len(target)
        if not 0 < n <= limits.size:
            raise ValueError(f"the target needs 1..{limits.size} joint angles, got {n}")
        reach = JointLimits(limits.names[:n], limits.lower[:n], limits.upper[:n],
                            limits.max_velocity[:n])
        self.base_target = reach.require_inside(target, "the reach target")
        self.reach_limits = reach
        self.target = self.base_target.copy()
        self.tolerance, self.noise, self.reward_type = tolerance_rad, target_noise_rad, reward_type
        self.name = name
        self.goal_description = (f"move joints {list(reach.names)} to the target configuration, "
                                 f"every joint within {np.degrees(tolerance_rad):.1f} degrees")
        self.state_names = tuple(f"{j}.position" for j in limits.names) + tuple(
            f"target.{j}" for j in reach.names)
        self.goal_dim = n

    def reset(self, rng: np.random.Generator) -> None:
        offset = rng.uniform(-self.noise, self.noise, self.base_target.shape) if self.noise \
            else 0.0
        self.target = np.clip(self.base_target + offset, self.reach_limits.lower,
                              self.reach_limits.upper)

    def error(self, reading: JointReading) -> np.ndarray:
        return reading.position[:self.goal_dim] - self.target

    def state(self, reading: JointReading) -> np.ndarray:
        return np.concatenate([reading.position, self.target]).astype(np.float32)

    def goal(self) -> np.ndarray:
        return self.target.astype(np.float32)

    def success(self, reading: JointReading) -> bool:
        return bool(np.abs(self.error(reading)).max() <= self.tolerance)

    def reward(self, reading: JointReading, success: bool) -> float:
        if self.reward_type == "dense":
            return -float(np.abs(self.error(reading)).max())
        return sparse_reward(success)
