"""Parameter declaration with descriptors, and waiting for a robot's spec: what every node of the
graph shares. A node declares its settings dataclasses (`settings.setting` fields) with
`declare_settings`, one parameter per field."""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

from myoe_msgs.srv import GetSpec
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from myoe_robot_interface import conversions
from myoe_robot_interface.settings import describe
from myoe_robot_interface.spec import RobotSpec

ARRAYS = {float: Parameter.Type.DOUBLE_ARRAY, str: Parameter.Type.STRING_ARRAY}


def declare_settings[T](node: Node, cls: type[T], prefix: str = "", **given: Any) -> T:
    """Declare a parameter per `setting` field of `cls` (`prefix` + its name, its default,
    description and range) and build `cls` from the values given, with `given` for the fields
    that are no parameters (e.g. a nested settings dataclass); its own checks raise
    ValueError."""
    values = {}
    for name, d in describe(cls).items():
        if d.items is not None:  # an array: its type spelled out (an empty default has none);
            # not given, the default; empty strings dropped (a launch file's [''] is no name)
            descriptor = ParameterDescriptor(description=d.doc, read_only=True)
            value = node.declare_parameter(prefix + name, ARRAYS[d.items], descriptor).value
            values[name] = tuple(d.items(v) for v in (value or d.default) if v != "")
        else:
            values[name] = declare(node, prefix + name, d.default, d.doc, low=d.low,
                                   high=d.high)
    return cls(**values, **given)


def declare(node: Node, name: str, default: Any, description: str, read_only: bool = True,
            low: float | None = None, high: float | None = None):
    """Declare one parameter with a description and return its value, of the default's type.

    A whole number given for a float parameter (`rate: 30` in a YAML) is taken as a float,
    where plain rclpy would refuse it; any other type mismatch is a ValueError naming it.
    `low`/`high` (inclusive) bound a number: they are the descriptor's range (what `ros2 param
    describe` shows), and a value outside them is a ValueError naming the parameter."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only,
                                     dynamic_typing=True)
    if low is not None or high is not None:
        set_range(descriptor, default, low, high)
    bounds = f"[{'' if low is None else low}, {'' if high is None else high}]"
    try:
        value = node.declare_parameter(name, default, descriptor).value
    except InvalidParameterValueException as err:  # rclpy's own range check
        raise ValueError(f"parameter {name!r} must be in {bounds} ({err})") from None
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if type(value) is not type(default):
        raise ValueError(f"parameter {name!r} must be of type {type(default).__name__} (like "
                         f"{default!r}), got {value!r}")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ValueError(f"parameter {name!r} must be in {bounds}, got {value!r}")
    return value


def set_range(descriptor: ParameterDescriptor, default: Any, low: float | None,
              high: float | None) -> None:
    """The descriptor's integer or floating-point range (an open end: the type's extreme).
    rclpy checks a value of the default's type against it; declare() checks every value."""
    if isinstance(default, bool) or not isinstance(default, int | float):
        raise TypeError(f"a range needs a number default, got {default!r}")
    if isinstance(default, int):
        descriptor.integer_range = [IntegerRange(
            from_value=int(low) if low is not None else -(2 ** 63),
            to_value=int(high) if high is not None else 2 ** 63 - 1, step=0)]
    else:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(low) if low is not None else -math.inf,
            to_value=float(high) if high is not None else math.inf, step=0.0)]


class SpecWaiter:
    """Asks a robot's get_spec until it answers, then calls `on_spec(spec)` once, without
    blocking the executor (so a robot in the same process can answer). `num_envs` is then the
    robot's answer too: how many environments it steps at once (1 but for a batched sim
    bridge)."""

    def __init__(self, node: Node, service: str, on_spec: Callable[[RobotSpec], None],
                 period: float = 0.2, callback_group=None) -> None:
        self.node, self.on_spec = node, on_spec
        self.client = node.create_client(GetSpec, service, callback_group=callback_group)
        self.future = None
        self.waited = 0.0
        self.period = period
        self.num_envs = 1
        self.timer = node.create_timer(period, self._poll, callback_group=callback_group)

    def _poll(self) -> None:
        if self.future is not None and self.future.done():
            self._answered(self.future)
            return
        self.waited += self.period
        if self.future is None:
            if self.client.service_is_ready():
                # answered in this timer's next tick: a timer cancelled from another callback
                # while a multi-threaded executor holds it ready fails that executor's take
                # ("timer is canceled"); cancelled in its own callback it cannot be
                self.future = self.client.call_async(GetSpec.Request())
            elif abs(self.waited % 5.0) < self.period / 2:
                self.node.get_logger().info(
                    f"waiting for the robot's {self.client.srv_name} service "
                    f"({self.waited:.0f} s)")

    def _answered(self, future) -> None:
        self.timer.cancel()
        self.node.destroy_timer(self.timer)
        self.num_envs = max(1, int(future.result().num_envs))
        self.on_spec(conversions.msg_to_spec(future.result().spec))
