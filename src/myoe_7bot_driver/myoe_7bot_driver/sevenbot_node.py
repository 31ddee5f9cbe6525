"""sevenbot_driver: the 7Bot behind the robot interface (see
`myoe_robot_interface.hardware.hardware_node` for the shared topics and services), for reaching
a target joint configuration. Torque off (e-stop, torque_enable false, teach mode) is the 7Bot's
forceless mode: the arm goes limp and a person can move it.

  ./myoe run myoe_7bot_driver sevenbot_driver --ros-args -p emulate:=true
"""

from __future__ import annotations

import sys

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.parameter import Parameter

from myoe_7bot_driver.emulator import SevenBotEmulator
from myoe_7bot_driver.reach_task import ReachTask
from myoe_7bot_driver.sevenbot_arm import SevenBotArm, degrees_per_tick
from myoe_robot_interface import params
from myoe_robot_interface.hardware.driver_node import run_driver
from myoe_robot_interface.hardware.hardware_node import HardwareNode


class SevenBotNode(HardwareNode):
    """The 7Bot driver node."""

    robot = "7bot"
    config_package = "myoe_7bot_driver"
    config_file = "sevenbot.yaml"

    def __init__(self, **kwargs) -> None:
        super().__init__("sevenbot_driver", **kwargs)

    def declare_robot_parameters(self) -> None:
        self.port = params.declare(self, "port", "", "serial port of the 7Bot (empty: the "
                                   "config's, /dev/tty7bot)")
        self.baud_rate = params.declare(self, "baud_rate", 115200, "serial baud rate")
        self.retries = params.declare(self, "serial_retries", 3, "retries of an unanswered read")
        self.feedback_rate = params.declare(self, "feedback_rate_hz", 50, "angle feedback frames "
                                            "per second asked of the arm (1..50)")
        self.target = list(self.declare_parameter(
            "target", Parameter.Type.DOUBLE_ARRAY, ParameterDescriptor(
                description="reach target, radians for the six arm joints (empty: [0.4, 0.5, "
                "0.3, 0.0, -0.3, 0.0])", read_only=True)).value or [0.4, 0.5, 0.3, 0.0, -0.3,
                                                                    0.0])
        self.tolerance = params.declare(self, "tolerance_rad", float(np.radians(5.0)),
                                        "success: every arm joint this close to the target")
        self.target_noise = params.declare(self, "target_noise_rad", 0.0, "redraw the target "
                                           "per episode within +- this (0: fixed target)")
        self.reward_type = params.declare(self, "reward_type", "sparse", "sparse (success - 1) "
                                          "or dense (minus the largest joint error)")
        self.task_name = params.declare(self, "task", "reach", "task name in the spec")

    def open_backend(self) -> SevenBotArm:
        self._check_resolution()
        port = self.port or self.config.get("port", "/dev/tty7bot")
        if self.p["emulate"]:
            units = SevenBotArm(self.config, "")  # not connected: only its angle conversion
            start = units.to_degrees(self.config["poses"].get("sleep", np.zeros(self.limits.size)))
            self.emulator = SevenBotEmulator(list(start))
            port = self.emulator.port
        arm = SevenBotArm(self.config, port, self.baud_rate, self.retries, self.feedback_rate)
        arm.on_retry = self._log_retry
        arm.connect()
        return arm

    def _check_resolution(self) -> None:
        """Angles are whole degrees: a step limit under one degree per tick would round every
        motion to a standstill."""
        slowest = min(float(self.limits.max_velocity.min()) * self.p["speed_scale"],
                      self.p["reset_speed_rad_s"])
        if degrees_per_tick(self.p["control_rate_hz"], slowest) < 1.0:
            raise ValueError(
                f"at {self.p['control_rate_hz']:g} Hz a joint at {slowest:.2f} rad/s moves "
                f"{degrees_per_tick(self.p['control_rate_hz'], slowest):.2f} degrees per tick, "
                "below the 7Bot's 1-degree resolution: lower control_rate_hz or raise "
                "reset_speed_rad_s / speed_scale")

    def make_task(self) -> ReachTask:
        return ReachTask(self.limits, self.target, self.tolerance, self.target_noise,
                         self.reward_type, self.task_name)


def main(args=None) -> int:
    return run_driver(SevenBotNode, name="sevenbot_driver", args=args)


if __name__ == "__main__":
    sys.exit(main())
