"""What a robot interface offers (observation and action spaces), as plain data.

The ROS message myoe_msgs/RobotSpec carries the same fields; `conversions` (of this package)
maps one to the other. The agent, the replay server and the converters build their shapes from
this.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any

import numpy as np

IMAGE_PREFIX = "image/"


@dataclasses.dataclass(frozen=True)
class RobotSpec:
    """Observation and action spaces of one robot/task, with joints and rate."""

    robot: str
    task: str
    state_dim: int
    action_dim: int
    action_low: tuple[float, ...]
    action_high: tuple[float, ...]
    camera_names: tuple[str, ...] = ()
    image_height: int = 64
    image_width: int = 64
    goal_dim: int = 0
    goal_description: str = ""
    state_names: tuple[str, ...] = ()
    control_rate_hz: float = 0.0  # 0: lockstep simulation
    max_episode_steps: int = 500
    joint_names: tuple[str, ...] = ()
    joint_lower: tuple[float, ...] = ()
    joint_upper: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        if self.action_dim <= 0:
            raise ValueError(f"action_dim must be positive, got {self.action_dim}")
        if len(self.action_low) != self.action_dim or len(self.action_high) != self.action_dim:
            raise ValueError(
                f"action_low/high need {self.action_dim} values each, got "
                f"{len(self.action_low)} and {len(self.action_high)}")
        if self.state_dim < 0 or self.goal_dim < 0:
            raise ValueError("state_dim and goal_dim must not be negative")
        if self.state_dim == 0 and not self.camera_names:
            raise ValueError("a robot spec needs a state vector or at least one camera")
        if len(self.joint_lower) != len(self.joint_names) or len(self.joint_upper) != len(
                self.joint_names):
            raise ValueError("joint_lower/upper need one value per joint name")

    @property
    def image_keys(self) -> tuple[str, ...]:
        return tuple(IMAGE_PREFIX + name for name in self.camera_names)

    def observation_shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of one observation's arrays, keyed as in an episode's columns."""
        shapes: dict[str, tuple[int, ...]] = {}
        if self.state_dim:
            shapes["state"] = (self.state_dim,)
        for key in self.image_keys:
            shapes[key] = (self.image_height, self.image_width, 3)
        if self.goal_dim:
            shapes["goal"] = (self.goal_dim,)
        return shapes

    def clip_action(self, action: np.ndarray) -> np.ndarray:
        return np.clip(action, np.asarray(self.action_low, np.float32),
                       np.asarray(self.action_high, np.float32)).astype(np.float32)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> RobotSpec:
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"unknown RobotSpec fields: {sorted(unknown)}")
        kwargs = {k: tuple(v) if isinstance(v, list) else v for k, v in data.items()}
        return cls(**kwargs)
