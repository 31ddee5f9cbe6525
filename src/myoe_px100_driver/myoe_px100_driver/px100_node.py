"""px100_driver: the Trossen PincherX-100 behind the robot interface (see
`myoe_robot_interface.hardware.hardware_node` for the shared topics and services), for block
picking.

Beyond the shared interface:
  sub  task_success (std_msgs/Bool)           success of this episode, from a person
                                              (`success_key`) or a detector node
  srv  reboot_servo (myoe_msgs/RebootServo)   reboot one servo (clears overload and other
                                              hardware errors)

  ./myoe run myoe_px100_driver px100_driver --ros-args -p emulate:=true
"""

from __future__ import annotations

import dataclasses
import sys

from myoe_msgs.srv import RebootServo
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from std_msgs.msg import Bool

from myoe_px100_driver.emulator import DynamixelBusEmulator
from myoe_px100_driver.pick_task import BlockPickingTask
from myoe_px100_driver.px100_arm import Px100Arm
from myoe_robot_interface import qos
from myoe_robot_interface.hardware.backend import SerialFault
from myoe_robot_interface.hardware.driver_node import run_driver
from myoe_robot_interface.hardware.hardware_node import HardwareNode
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.settings import setting

EMULATED_LATENCY_MS = 50.0  # the reply window's latency term on the emulated bus, at least


@dataclasses.dataclass(frozen=True)
class Px100Settings:
    port: str = setting("", "serial port of the U2D2 (empty: the config's, /dev/ttyDXL)")
    baud_rate: int = setting(0, "bus baud rate (0: the config's, 1000000)", low=0)
    serial_retries: int = setting(3, "retries of a failed bus transaction before it counts as "
                                  "an error", low=0)
    latency_timer_ms: float = setting(16.0, "the USB adapter's latency timer: a reply is "
                                      "awaited 2x this + 2 ms", low=0.0)
    task: str = setting("block_picking", "task name in the spec")


class Px100Node(HardwareNode):
    """The PincherX-100 driver node."""

    robot = "px100"
    config_package = "myoe_px100_driver"
    config_file = "px100.yaml"

    def __init__(self, **kwargs) -> None:
        super().__init__("px100_driver", **kwargs)
        self.sub_success = self.create_subscription(Bool, "task_success", self.on_success,
                                                    qos.STEPS)
        self.srv_reboot = self.create_service(RebootServo, "reboot_servo", self.on_reboot,
                                              callback_group=MutuallyExclusiveCallbackGroup())

    def declare_robot_parameters(self) -> None:
        self.robot_settings = declare_settings(self, Px100Settings)

    def open_backend(self) -> Px100Arm:
        r = self.robot_settings
        port = r.port or self.config.get("port", "/dev/ttyDXL")
        latency = r.latency_timer_ms
        if self.p.emulate:
            self.emulator = self._start_emulator()
            port = self.emulator.port
            # the emulator answers from a thread of this process, behind the executor's
            latency = max(latency, EMULATED_LATENCY_MS)
        arm = Px100Arm(self.config, port, r.baud_rate or self.config.get("baud_rate", 1_000_000),
                       retries=r.serial_retries, latency_ms=latency,
                       control_period_s=self.period)
        arm.on_retry = self._log_retry
        arm.connect()
        return arm

    def _start_emulator(self) -> DynamixelBusEmulator:
        start = self.config["poses"].get("sleep", [0.0] * self.limits.size)
        ids = [int(j["id"]) for j in self.config["joints"]]
        stops = {i: (lo - 0.05, hi + 0.05)
                 for i, lo, hi in zip(ids, self.limits.lower, self.limits.upper)}
        return DynamixelBusEmulator(dict(zip(ids, start)), stops=stops)

    def make_task(self) -> BlockPickingTask:
        return BlockPickingTask(self.limits.names, self.robot_settings.task)

    def on_success(self, msg: Bool) -> None:
        self.task.signal(msg.data)
        self.get_logger().info(f"task_success: {msg.data}")

    def on_reboot(self, request: RebootServo.Request, response: RebootServo.Response):
        try:
            self.backend.reboot(int(request.servo_id))
            response.success, response.message = True, f"servo {request.servo_id} rebooted"
        except (SerialFault, ValueError) as err:
            response.success, response.message = False, str(err)
        self.get_logger().info(response.message)
        self.publish_diagnostics()
        return response


def main(args=None) -> int:
    return run_driver(Px100Node, name="px100_driver", args=args)


if __name__ == "__main__":
    sys.exit(main())
