"""The PincherX-100 as a `RobotBackend`: five XL430 servos (waist, shoulder, elbow, wrist_angle,
gripper) on one Dynamixel bus. The arm joints run in position mode with a velocity and
acceleration profile; the gripper runs in PWM mode (its position target becomes a bounded PWM,
so it squeezes a block with at most `pwm_limit`) or in position mode. ROS-free.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from myoe_agent.hardware.backend import JointReading, RobotBackend
from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import CAUSES, DynamixelBus, DynamixelError

GRIPPER_MODES = ("pwm", "position")


class Px100Arm(RobotBackend):
    """Open with `connect()`; every method raises DynamixelError (a SerialFault)."""

    def __init__(self, config: dict[str, Any], port: str, baud_rate: int, retries: int = 3,
                 profile_velocity: float | None = None, error_check_period_s: float = 1.0,
                 bus: DynamixelBus | None = None) -> None:
        self.config = config
        self.limits = config["limits"]
        self.port = port
        self.ids = [int(j["id"]) for j in config["joints"]]
        self.id_names = {i: n for i, n in zip(self.ids, self.limits.names)}
        gripper = config.get("gripper") or {}
        self.gripper = self.limits.names.index(gripper["joint"]) if gripper else None
        self.gripper_mode = gripper.get("mode", "pwm") if gripper else "position"
        if self.gripper_mode not in GRIPPER_MODES:
            raise ValueError(f"gripper mode must be one of {GRIPPER_MODES} (the XL430 has no "
                             f"current mode), got {self.gripper_mode!r}")
        self.pwm_limit = int(gripper.get("pwm_limit", 350))
        self.pwm_gain = float(gripper.get("pwm_per_rad", 600.0))
        profile = config.get("profile", {})
        self.profile_velocity = float(profile_velocity or profile.get("velocity_rad_s", 2.0))
        self.profile_acceleration = float(profile.get("acceleration_rad_s2", 10.0))
        self.bus = bus or DynamixelBus(port, baud_rate, retries)
        self.stats = self.bus.stats
        self.models: dict[int, int] = {}
        self.hardware_errors: dict[int, list[str]] = {}
        self.error_check_period_s = error_check_period_s
        self._next_error_check = 0.0
        self._position = np.zeros(self.limits.size)
        self.torque_on = False

    @property
    def position_ids(self) -> list[int]:
        """Servos driven by goal position (all but a PWM gripper)."""
        return [i for k, i in enumerate(self.ids)
                if not (k == self.gripper and self.gripper_mode == "pwm")]

    def name(self, servo_id: int) -> str:
        return f"{self.id_names.get(servo_id, '?')} (ID {servo_id})"

    # --- start-up ----------------------------------------------------------------------------

    def connect(self) -> None:
        """Open the port, check every servo answers a ping, set modes and profiles, torque on."""
        self.bus.on_retry = self._relay_retry
        self.bus.open()
        missing = self.bus.missing(self.ids)
        if missing:
            names = ", ".join(self.name(i) for i in missing)
            raise DynamixelError(f"no answer to a ping from servo(s) {names} on {self.port} at "
                                 f"{self.bus.baud_rate} baud: {CAUSES}", missing[0])
        self.models = {i: self.bus.ping(i) for i in self.ids}
        for servo_id in self.ids:
            self.configure(servo_id)
        self.set_torque(True)

    def configure(self, servo_id: int) -> None:
        """Operating mode (needs torque off) and motion profile of one servo."""
        self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, 0)
        k = self.ids.index(servo_id)
        pwm = k == self.gripper and self.gripper_mode == "pwm"
        mode = xl430.MODE_PWM if pwm else xl430.MODE_POSITION
        if self.bus.read(servo_id, xl430.OPERATING_MODE, 1) != mode:
            self.bus.write(servo_id, xl430.OPERATING_MODE, 1, mode)
        if not pwm:
            velocity = max(1, round(min(self.profile_velocity, self.limits.max_velocity[k])
                                    / xl430.VELOCITY_UNIT))
            self.bus.write(servo_id, xl430.PROFILE_VELOCITY, 4, velocity)
            self.bus.write(servo_id, xl430.PROFILE_ACCELERATION, 4,
                           max(1, round(self.profile_acceleration / xl430.ACCELERATION_UNIT)))

    # --- the control loop --------------------------------------------------------------------

    def read(self) -> JointReading:
        data = self.bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, self.ids)
        raw = np.array([[xl430.signed(int.from_bytes(d[0:2], "little"), 2),
                         xl430.signed(int.from_bytes(d[2:6], "little"), 4),
                         xl430.signed(int.from_bytes(d[6:10], "little"), 4)]
                        for d in (data[i] for i in self.ids)], np.float64)
        self._position = xl430.ticks_to_rad(raw[:, 2])
        if time.monotonic() >= self._next_error_check:
            self._check_hardware_errors()
        return JointReading(position=self._position.copy(),
                            velocity=raw[:, 1] * xl430.VELOCITY_UNIT,
                            effort=raw[:, 0] * xl430.LOAD_UNIT)

    def write(self, targets: np.ndarray) -> None:
        targets = np.asarray(targets, np.float64)
        ticks = xl430.rad_to_ticks(targets)
        goals = {i: int(ticks[self.ids.index(i)]) for i in self.position_ids}
        self.bus.sync_write(xl430.GOAL_POSITION, 4, goals)
        if self.gripper is not None and self.gripper_mode == "pwm":
            error = targets[self.gripper] - self._position[self.gripper]
            pwm = int(np.clip(self.pwm_gain * error, -self.pwm_limit, self.pwm_limit))
            self.bus.sync_write(xl430.GOAL_PWM, 2, {self.ids[self.gripper]: pwm})

    def set_torque(self, enabled: bool) -> None:
        """Torque on holds the present position (goals set first, gripper PWM 0); every servo is
        tried, and the failures are reported together."""
        if enabled:
            reading = self.read()
            self.write(reading.position)
            if self.gripper is not None and self.gripper_mode == "pwm":
                self.bus.write(self.ids[self.gripper], xl430.GOAL_PWM, 2, 0)
        failed = []
        for servo_id in self.ids:
            try:
                self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, int(enabled))
            except DynamixelError as err:
                if err.link_lost:
                    raise
                failed.append((servo_id, str(err)))
        self.torque_on = enabled and not failed
        if failed:
            raise DynamixelError(f"torque {'on' if enabled else 'off'} failed for "
                                 + "; ".join(f"{self.name(i)}: {e}" for i, e in failed),
                                 failed[0][0])

    def reboot(self, servo_id: int) -> None:
        """Reboot one servo (clears a hardware error), restore its mode and profile, and give
        it torque again if the arm had torque."""
        if servo_id not in self.ids:
            raise ValueError(f"servo ID {servo_id} is not one of this arm's {self.ids}")
        self.bus.reboot(servo_id)
        deadline = time.monotonic() + 2.0
        while True:  # the servo answers again once its firmware is up
            try:
                self.bus.ping(servo_id)
                break
            except DynamixelError:
                if time.monotonic() > deadline:
                    raise
        self.configure(servo_id)
        if self.torque_on:
            k = self.ids.index(servo_id)
            present = self.bus.read(servo_id, xl430.PRESENT_POSITION, 4)
            if k != self.gripper or self.gripper_mode != "pwm":
                self.bus.write(servo_id, xl430.GOAL_POSITION, 4, present)
            self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, 1)
        self._check_hardware_errors()

    def _check_hardware_errors(self) -> None:
        self._next_error_check = time.monotonic() + self.error_check_period_s
        errors = {}
        for servo_id in self.ids:
            status = self.bus.read(servo_id, xl430.HARDWARE_ERROR_STATUS, 1)
            if status:
                errors[servo_id] = xl430.hardware_errors(status) or [f"status {status}"]
        self.hardware_errors = errors

    def close(self) -> None:
        self.bus.close()

    def _relay_retry(self, message: str) -> None:
        if self.on_retry is not None:  # the bus counts retries in the shared stats itself
            self.on_retry(message)

    # --- diagnostics -------------------------------------------------------------------------

    def info(self) -> dict[str, str]:
        return {"port": self.port, "baud_rate": str(self.bus.baud_rate),
                "low_latency": str(self.bus.low_latency),
                "models": ",".join(f"{i}:{m}" for i, m in self.models.items()),
                "gripper_mode": self.gripper_mode}

    def health(self) -> tuple[str, str]:
        if self.hardware_errors:
            return "error", "; ".join(
                f"{self.name(i)}: {', '.join(e)} (torque is off on it; call reboot_servo)"
                for i, e in self.hardware_errors.items())
        return "ok", ""
