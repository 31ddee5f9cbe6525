"""The per-robot YAML of a driver package: joints (name, servo id, limits, speed), named poses
(sleep, reset, ...) and the arm's fixed settings; and the RobotSpec a driver builds from it.
Runtime settings are ROS parameters instead."""

from __future__ import annotations

import os
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from myoe_robot_interface.hardware.backend import HardwareTask
from myoe_robot_interface.hardware.safety import JointLimits
from myoe_robot_interface.spec import RobotSpec

if TYPE_CHECKING:
    from myoe_robot_interface.hardware.node_params import HardwareSettings


def default_config_path(package: str, filename: str) -> str:
    """`<share of package>/config/<filename>` from the ament index."""
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory(package), "config", filename)


def load_robot_config(path: str) -> dict[str, Any]:
    """Read and check a robot YAML: it must have a non-empty `joints` list and a `poses` map."""
    if not os.path.isfile(path):
        raise ValueError(f"robot config {path!r} does not exist")
    with open(path, encoding="utf-8") as handle:
        config = yaml.safe_load(handle) or {}
    if not isinstance(config, dict) or not isinstance(config.get("joints"), list) \
            or not config["joints"]:
        raise ValueError(f"robot config {path!r} needs a non-empty 'joints' list")
    config.setdefault("poses", {})
    config["limits"] = JointLimits.from_config(config["joints"])
    for name in config["poses"]:
        pose(config, name)  # every pose must fit the limits
    return config


def pose(config: dict[str, Any], name: str) -> np.ndarray:
    """A named pose of the config, checked against its joint limits."""
    poses = config.get("poses", {})
    if name not in poses:
        raise ValueError(f"the robot config has no pose {name!r} (it has {sorted(poses)})")
    return config["limits"].require_inside(poses[name], f"pose {name!r}")


def pose_or_override(config: dict[str, Any], name: str, override: list[float]) -> np.ndarray:
    """A ROS parameter's pose when given (non-empty), else the config's named pose."""
    if len(override):
        return config["limits"].require_inside(list(override), f"parameter pose {name!r}")
    return pose(config, name)


def make_spec(robot: str, task: HardwareTask, limits: JointLimits, p: HardwareSettings,
              camera: str = "") -> RobotSpec:
    """The RobotSpec of a hardware driver: joint position targets as actions (bounded by the
    joint limits), the task's state and goal, one camera when `camera` names it."""
    lower, upper = tuple(limits.lower.tolist()), tuple(limits.upper.tolist())
    return RobotSpec(
        robot=robot, task=task.name, goal_description=task.goal_description,
        state_dim=len(task.state_names), state_names=task.state_names,
        camera_names=(camera,) if camera else (), image_height=p.image_height,
        image_width=p.image_width, goal_dim=task.goal_dim, action_dim=limits.size,
        action_low=lower, action_high=upper, control_rate_hz=p.control_rate_hz,
        max_episode_steps=p.episode.max_episode_steps, joint_names=limits.names, joint_lower=lower,
        joint_upper=upper)
