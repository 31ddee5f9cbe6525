"""The standard messages a hardware driver publishes beside the robot interface: joint states and
diagnostics. (Observation/Action/Image conversions live in `myoe_robot_interface.conversions`.)"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from sensor_msgs.msg import JointState

from myoe_robot_interface.hardware.backend import JointReading

LEVELS = {"ok": DiagnosticStatus.OK, "warn": DiagnosticStatus.WARN,
          "error": DiagnosticStatus.ERROR, "stale": DiagnosticStatus.STALE}


def joint_state(names: Sequence[str], reading: JointReading, stamp: Time) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(names)
    msg.position = [float(v) for v in reading.position]
    msg.velocity = [float(v) for v in reading.velocity]
    msg.effort = [float(v) for v in reading.effort]
    return msg


def diagnostic(name: str, level: str, message: str, hardware_id: str,
               values: Mapping[str, object], stamp: Time) -> DiagnosticArray:
    """One DiagnosticStatus in an array, `level` one of ok, warn, error, stale."""
    if level not in LEVELS:
        raise ValueError(f"diagnostic level must be one of {sorted(LEVELS)}, got {level!r}")
    status = DiagnosticStatus(level=LEVELS[level], name=name, message=message,
                              hardware_id=hardware_id,
                              values=[KeyValue(key=str(k), value=str(v))
                                      for k, v in values.items()])
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status]
    return array


def level_name(level: bytes) -> str:
    """The name of a DiagnosticStatus level byte (for logs and tests)."""
    for name, value in LEVELS.items():
        if value == level:
            return name
    return f"unknown({level!r})"
