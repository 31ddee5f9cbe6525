"""One read-only ROS parameter per field of a core settings dataclass (core.conf.settings)."""

from __future__ import annotations

from typing import Any

from rclpy.node import Node

from myoe_agent.core.conf.settings import describe
from myoe_robot_interface import params


def declare_settings[T](node: Node, cls: type[T], prefix: str = "", **given: Any) -> T:
    """Declare a parameter per `setting` field of `cls` (`prefix` + its name, its default,
    description and range) and build `cls` from the values given, with `given` for the fields
    that are no parameters (e.g. a nested settings dataclass); its own checks raise
    ValueError."""
    values = {name: params.declare(node, prefix + name, d.default, d.doc, low=d.low, high=d.high)
              for name, d in describe(cls).items()}
    return cls(**values, **given)
