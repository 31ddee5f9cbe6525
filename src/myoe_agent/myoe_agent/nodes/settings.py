"""One read-only ROS parameter per field of a core settings dataclass (core.settings)."""

from __future__ import annotations

from rclpy.node import Node

from myoe_agent.core.settings import describe
from myoe_robot_interface import params


def declare_settings[T](node: Node, cls: type[T]) -> T:
    """Declare a parameter per field of `cls` (its name, default and description) and build
    `cls` from the values given (its own checks raise ValueError)."""
    values = {name: params.declare(node, name, default, doc)
              for name, (default, doc) in describe(cls).items()}
    return cls(**values)
