"""What every hardware driver's executable shares: how it runs (`run_driver`)."""

from __future__ import annotations

from collections.abc import Callable

from rclpy.executors import MultiThreadedExecutor

from myoe_robot_interface.hardware.backend import SerialFault
from myoe_robot_interface.hardware.hardware_node import HardwareNode
from myoe_robot_interface.run_node import run_node


def run_driver(factory: Callable[[], HardwareNode], *, name: str,
               args: list[str] | None = None) -> int:
    """run_node for a driver: three executor threads (the control loop, the safety services and
    the rest each have a callback group), and status 1 with the reason when the start-up
    checks fail (missing servos, a port that does not open: SerialFault; bad parameters)."""
    return run_node(factory, name=name, executor=lambda: MultiThreadedExecutor(num_threads=3),
                    errors=(SerialFault, ValueError), args=args)
