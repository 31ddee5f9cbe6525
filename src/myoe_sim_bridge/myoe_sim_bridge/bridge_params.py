"""The sim bridge's ROS parameters: the simulator to build and how to serve it."""

from __future__ import annotations

import dataclasses
from typing import Any

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from myoe_robot_interface import params
from myoe_sim_bridge.envs.registry import ROBOT_OPTIONS


@dataclasses.dataclass(frozen=True)
class BridgeParams:
    robot: str
    task: str
    options: dict[str, Any]  # make_env's keyword arguments
    frame_id: str
    num_envs: int
    groups: int


def declare_bridge_params(node: Node) -> BridgeParams:
    """Declare every parameter of the sim bridge on `node` and return their values; a
    ValueError names a bad one."""
    robot = params.declare(node, "robot", "metaworld", "metaworld | robosuite | kitchen | "
                           "pointmass")
    task = params.declare(node, "task", "button-press-v3", "task name of the robot")
    options = {
        "seed": params.declare(node, "seed", 0, "seed of the simulator's randomness"),
        "max_episode_steps": params.declare(
            node, "max_episode_steps", 0, "actions per episode (0: the simulator's default: "
            "Meta-World 500, robosuite 1000, Kitchen 280 simulator steps)"),
        "action_repeat": params.declare(node, "action_repeat", 1, "simulator steps per action "
                                        "(reward summed, success if any)"),
        "cameras": _declare_cameras(node),
        "image_size": params.declare(node, "image_size", 64, "square image size (pixels)"),
        "use_state": params.declare(node, "use_state", True, "send the state vector"),
        "action_noise": params.declare(node, "action_noise", True, "Kitchen: robot and object "
                                       "noise with the reference's ratios"),
        "reward": params.declare(node, "reward", "sparse", "sparse (the paper's: Meta-World "
                                 "success - 1, else success) | success | dense"),
        "terminate_on_success": params.declare(node, "terminate_on_success", False,
                                               "end the episode at the first success"),
    }
    for name, default in ROBOT_OPTIONS.get(robot, {}).items():
        options[name] = params.declare(node, name, default, f"{robot} option")
    frame_id = params.declare(node, "frame_id", robot, "header frame_id")
    num_envs = params.declare(node, "num_envs", 1, "environments stepped in lockstep (> 1: "
                              "ObservationBatch/ActionBatch topics)")
    if num_envs < 1:
        raise ValueError(f"num_envs must be at least 1, got {num_envs}")
    groups = params.declare(node, "groups", 1, "step the num_envs envs in this many groups of "
                            "num_envs / groups, each published as its own ObservationBatch as "
                            "soon as its actions arrive: the simulator steps one group while "
                            "the actor computes another's actions (2 overlaps the two on two "
                            "cores; 1: the whole batch at once)")
    if groups < 1 or num_envs % groups:  # (so groups > 1 needs num_envs > 1)
        raise ValueError(f"groups must be at least 1 and divide num_envs ({num_envs}) with "
                         f"num_envs > 1, got {groups}")
    return BridgeParams(robot, task, options, frame_id, num_envs, groups)


def _declare_cameras(node: Node) -> tuple[str, ...]:
    descriptor = ParameterDescriptor(description="camera names (none: state only, no "
                                     "rendering)", read_only=True)
    value = node.declare_parameter("cameras", Parameter.Type.STRING_ARRAY, descriptor).value
    return tuple(name for name in (value or []) if name)
