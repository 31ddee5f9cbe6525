"""sevenbot_driver: the 7Bot behind the robot interface (see
`myoe_robot_interface.hardware.hardware_node` for the shared topics and services), for reaching
a target joint configuration. Torque off (e-stop, torque_enable false, teach mode) is the 7Bot's
forceless mode: the arm goes limp and a person can move it.

  ./myoe run myoe_7bot_driver sevenbot_driver --ros-args -p emulate:=true
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np

from myoe_7bot_driver.emulator import SevenBotEmulator
from myoe_7bot_driver.reach_task import ReachTask
from myoe_7bot_driver.sevenbot_arm import SevenBotArm, degrees_per_tick
from myoe_robot_interface.hardware.driver_node import run_driver
from myoe_robot_interface.hardware.hardware_node import HardwareNode
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.settings import setting


@dataclasses.dataclass(frozen=True)
class SevenBotSettings:
    port: str = setting("", "serial port of the 7Bot (empty: the config's, /dev/tty7bot)")
    baud_rate: int = setting(115200, "serial baud rate", low=1)
    serial_retries: int = setting(3, "retries of an unanswered read", low=0)
    feedback_rate_hz: int = setting(50, "angle feedback frames per second asked of the arm",
                                    low=1, high=50)
    target: tuple[float, ...] = setting((0.4, 0.5, 0.3, 0.0, -0.3, 0.0), "reach target, "
                                        "radians for the six arm joints", items=float)
    tolerance_rad: float = setting(float(np.radians(5.0)), "success: every arm joint this "
                                   "close to the target", low=0.0)
    target_noise_rad: float = setting(0.0, "redraw the target per episode within +- this (0: "
                                      "fixed target)", low=0.0)
    reward_type: str = setting("sparse", "sparse (success - 1) or dense (minus the largest "
                               "joint error)")
    task: str = setting("reach", "task name in the spec")


class SevenBotNode(HardwareNode):
    """The 7Bot driver node."""

    robot = "7bot"
    config_package = "myoe_7bot_driver"
    config_file = "sevenbot.yaml"

    def __init__(self, **kwargs) -> None:
        super().__init__("sevenbot_driver", **kwargs)

    def declare_robot_parameters(self) -> None:
        self.robot_settings = declare_settings(self, SevenBotSettings)

    def open_backend(self) -> SevenBotArm:
        self._check_resolution()
        r = self.robot_settings
        port = r.port or self.config.get("port", "/dev/tty7bot")
        if self.p.emulate:
            units = SevenBotArm(self.config, "")  # not connected: only its angle conversion
            start = units.to_degrees(self.config["poses"].get("sleep", np.zeros(self.limits.size)))
            self.emulator = SevenBotEmulator(list(start))
            port = self.emulator.port
        arm = SevenBotArm(self.config, port, r.baud_rate, r.serial_retries, r.feedback_rate_hz)
        arm.on_retry = self._log_retry
        arm.connect()
        return arm

    def _check_resolution(self) -> None:
        """Angles are whole degrees: a step limit under one degree per tick would round every
        motion to a standstill."""
        slowest = min(float(self.limits.max_velocity.min()) * self.p.speed_scale,
                      self.p.episode.reset_speed_rad_s)
        if degrees_per_tick(self.p.control_rate_hz, slowest) < 1.0:
            raise ValueError(
                f"at {self.p.control_rate_hz:g} Hz a joint at {slowest:.2f} rad/s moves "
                f"{degrees_per_tick(self.p.control_rate_hz, slowest):.2f} degrees per tick, "
                "below the 7Bot's 1-degree resolution: lower control_rate_hz or raise "
                "reset_speed_rad_s / speed_scale")

    def make_task(self) -> ReachTask:
        r = self.robot_settings
        return ReachTask(self.limits, list(r.target), r.tolerance_rad, r.target_noise_rad,
                         r.reward_type, r.task)


def main(args=None) -> int:
    return run_driver(SevenBotNode, name="sevenbot_driver", args=args)


if __name__ == "__main__":
    sys.exit(main())
