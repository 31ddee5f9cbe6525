"""The PincherX-100 as a `RobotBackend`: five XL430 servos (waist, shoulder, elbow, wrist_angle,
gripper) on one Dynamixel bus. The arm joints run in position mode with a velocity and
acceleration profile. The gripper runs in position mode with its PWM Limit set to `pwm_limit`
(the servo closes the loop itself, so it settles at any control rate, and squeezes a block with
at most that PWM), or in PWM mode, where its position target becomes a PWM whose gain is scaled
by the control period (`gripper_pwm`). A servo's hardware error (overload, overheating,
voltage) shows as the alert bit of its status in the cyclic sync read. ROS-free.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import (
    CAUSES,
    CORRUPTION_CAUSES,
    DynamixelBus,
    DynamixelError,
)
from myoe_robot_interface.hardware.backend import JointReading, RobotBackend

GRIPPER_MODES = ("pwm", "position")
RAD_S_PER_PWM = xl430.NO_LOAD_SPEED / xl430.PWM_MAX  # an unloaded XL430's speed per PWM unit
PING_LOST_S = 0.5  # a lost servo is pinged at most this often (a silent ping waits its timeout)


def gripper_pwm(error: float, period_s: float, gain: float, limit: float,
                settle_fraction: float = 0.5, deadband: float = 0.01) -> int:
    """The PWM for a gripper `error` rad from its target, held for one control period.

    The gain is at most `gain` PWM/rad, and at most what closes `settle_fraction` of the error
    within `period_s` at the servo's unloaded speed: a PWM held for a whole period then never
    carries the gripper past its target, at any rate (at 1 Hz the fixed 600 PWM/rad of before
    moved it ~4 rad per tick and it banged between its stops). Saturates at +-`limit`; 0
    within `deadband` of the target.
    """
    if abs(error) <= deadband:
        return 0
    gain = min(gain, settle_fraction / (RAD_S_PER_PWM * period_s))
    return int(round(max(-limit, min(limit, gain * error))))


class Px100Arm(RobotBackend):
    """Open with `connect()`; every method raises DynamixelError (a SerialFault)."""

    def __init__(self, config: dict[str, Any], port: str, baud_rate: int, retries: int = 3,
                 profile_velocity: float | None = None, bus: DynamixelBus | None = None,
                 latency_ms: float = 16.0, control_period_s: float = 0.1) -> None:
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
        if not 0 < self.pwm_limit <= xl430.PWM_MAX:
            raise ValueError(f"gripper pwm_limit must be in (0, {xl430.PWM_MAX}], got "
                             f"{self.pwm_limit}")
        self.pwm_gain = float(gripper.get("pwm_per_rad", 600.0))
        self.pwm_settle_fraction = float(gripper.get("pwm_settle_fraction", 0.5))
        self.pwm_deadband = float(gripper.get("pwm_deadband_rad", 0.01))
        if not 0 < self.pwm_settle_fraction <= 1:
            raise ValueError(f"gripper pwm_settle_fraction must be in (0, 1], got "
                             f"{self.pwm_settle_fraction}")
        if not control_period_s > 0:
            raise ValueError(f"control_period_s must be positive, got {control_period_s}")
        self.control_period_s = float(control_period_s)
        if self.gripper is not None:  # the safety layer's speed limit, in PWM
            vmax = self.limits.max_velocity[self.gripper]
            if math.isfinite(vmax):
                self.pwm_limit = min(self.pwm_limit, max(1, int(vmax / RAD_S_PER_PWM)))
        profile = config.get("profile", {})
        self.profile_velocity = float(profile_velocity or profile.get("velocity_rad_s", 2.0))
        self.profile_acceleration = float(profile.get("acceleration_rad_s2", 10.0))
        self.bus = bus or DynamixelBus(port, baud_rate, retries, latency_ms=latency_ms)
        self.bus.names = dict(self.id_names)
        self.stats = self.bus.stats
        self.models: dict[int, int] = {}
        self.hardware_errors: dict[int, list[str]] = {}
        self._position = np.zeros(self.limits.size)
        self.torque_on = False
        self.lost: set[int] = set()  # servo IDs that stopped answering (unplugged), not re-armed
        self._answering: set[int] = set()  # of them, those that answered their last ping
        self.lost_why = ""
        self._pinged = -math.inf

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
        missing, damaged = self.bus.probe(self.ids)
        if missing:
            names = ", ".join(self.name(i) for i in missing)
            raise DynamixelError(f"no answer to a ping from servo(s) {names} on {self.port} at "
                                 f"{self.bus.baud_rate} baud: {CAUSES}", missing[0])
        if damaged:
            names = ", ".join(self.name(i) for i in damaged)
            raise DynamixelError(f"only damaged replies to a ping from servo(s) {names} on "
                                 f"{self.port}: {CORRUPTION_CAUSES}", damaged[0], corrupt=True)
        self.models = {i: self.bus.ping(i) for i in self.ids}
        for servo_id in self.ids:
            self.configure(servo_id)
        self.set_torque(True)

    def configure(self, servo_id: int) -> None:
        """Operating mode and the gripper's PWM Limit (EEPROM: torque off, written only when
        they differ) and the motion profile of one servo."""
        self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, 0)
        k = self.ids.index(servo_id)
        pwm = k == self.gripper and self.gripper_mode == "pwm"
        mode = xl430.MODE_PWM if pwm else xl430.MODE_POSITION
        if self.bus.read(servo_id, xl430.OPERATING_MODE, 1) != mode:
            self.bus.write(servo_id, xl430.OPERATING_MODE, 1, mode)
        if k == self.gripper and self.bus.read(servo_id, xl430.PWM_LIMIT, 2) != self.pwm_limit:
            self.bus.write(servo_id, xl430.PWM_LIMIT, 2, self.pwm_limit)  # the grip strength
        if not pwm:
            velocity = max(1, round(min(self.profile_velocity, self.limits.max_velocity[k])
                                    / xl430.VELOCITY_UNIT))
            self.bus.write(servo_id, xl430.PROFILE_VELOCITY, 4, velocity)
            self.bus.write(servo_id, xl430.PROFILE_ACCELERATION, 4,
                           max(1, round(self.profile_acceleration / xl430.ACCELERATION_UNIT)))

    # --- the control loop --------------------------------------------------------------------

    def read(self) -> JointReading:
        """Every joint that answers; a servo that stops answering is lost from then on (NaN,
        the others read on) until rearm(); the lost ones are pinged at most every PING_LOST_S
        (`back`: those that answered their last ping)."""
        ids = [i for i in self.ids if i not in self.lost]
        try:
            data = self.bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, ids)
        except DynamixelError as err:
            if err.link_lost or not err.silent or len(err.silent) == len(ids):
                raise
            self.lost |= set(err.silent)
            self._answering -= set(err.silent)
            self.lost_why = str(err)  # names the joints, with the usual causes
            ids = [i for i in self.ids if i not in self.lost]
            data = self.bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, ids)
        raw = np.full((len(self.ids), 3), np.nan)
        for k, servo_id in enumerate(self.ids):
            if servo_id in data:
                d = data[servo_id]
                raw[k] = [xl430.signed(int.from_bytes(d[0:2], "little"), 2),
                          xl430.signed(int.from_bytes(d[2:6], "little"), 4),
                          xl430.signed(int.from_bytes(d[6:10], "little"), 4)]
        self._position = xl430.ticks_to_rad(raw[:, 2])
        if self.bus.alerts != set(self.hardware_errors):
            self._check_hardware_errors()
        now = time.monotonic()
        if self.lost and now - self._pinged >= PING_LOST_S:  # not every read: keep the rate
            self._answering = {i for i in self.lost if self.bus.answers(i)}
            self._pinged = now
        lost = tuple(self.ids.index(i) for i in sorted(self.lost))
        back = tuple(self.ids.index(i) for i in sorted(self.lost & self._answering))
        return JointReading(position=self._position.copy(),
                            velocity=raw[:, 1] * xl430.VELOCITY_UNIT,
                            effort=raw[:, 0] * xl430.LOAD_UNIT, lost=lost, back=back)

    def rearm(self) -> list[int]:
        back = [i for i in sorted(self.lost) if self.bus.answers(i)]
        self._answering -= set(back)
        for servo_id in back:  # after its power cycle: torque off, RAM at the defaults
            self.configure(servo_id)
            if self.torque_on:
                self._hold_here(servo_id)
                self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, 1)
            self.lost.discard(servo_id)
        return [self.ids.index(i) for i in back]

    def _hold_here(self, servo_id: int) -> None:
        """The servo's goal at its present position (Goal PWM 0 on a PWM gripper)."""
        k = self.ids.index(servo_id)
        if k == self.gripper and self.gripper_mode == "pwm":
            self.bus.write(servo_id, xl430.GOAL_PWM, 2, 0)
        else:
            present = self.bus.read(servo_id, xl430.PRESENT_POSITION, 4)
            self.bus.write(servo_id, xl430.GOAL_POSITION, 4, present)

    def write(self, targets: np.ndarray) -> None:
        targets = np.asarray(targets, np.float64)
        ticks = xl430.rad_to_ticks(np.nan_to_num(targets))
        goals = {i: int(ticks[self.ids.index(i)]) for i in self.position_ids
                 if i not in self.lost and np.isfinite(targets[self.ids.index(i)])}
        self.bus.sync_write(xl430.GOAL_POSITION, 4, goals)
        if self.gripper is not None and self.gripper_mode == "pwm" \
                and self.ids[self.gripper] not in self.lost:
            pwm = gripper_pwm(targets[self.gripper] - self._position[self.gripper],
                              self.control_period_s, self.pwm_gain, self.pwm_limit,
                              self.pwm_settle_fraction, self.pwm_deadband)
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
        for servo_id in (i for i in self.ids if i not in self.lost):  # a lost one: at rearm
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
        it torque again if the arm had torque: holding where it is, its goal (Goal Position,
        or Goal PWM 0 on a PWM gripper: after a reboot it is the PWM Limit) written first."""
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
            self._hold_here(servo_id)
            self.bus.write(servo_id, xl430.TORQUE_ENABLE, 1, 1)
        self.bus.alerts.discard(servo_id)  # the reboot cleared it; the next status tells
        self._check_hardware_errors()

    def _check_hardware_errors(self) -> None:
        """Read the Hardware Error Status of the servos whose last status carried the alert
        bit (none in a healthy arm: no bus time)."""
        errors = {}
        for servo_id in sorted(self.bus.alerts):
            status = self.bus.read(servo_id, xl430.HARDWARE_ERROR_STATUS, 1)
            if status:
                errors[servo_id] = xl430.hardware_errors(status) or [f"status {status}"]
        self.hardware_errors = errors

    def servo_name(self, servo_id: int) -> str:
        return self.name(servo_id)

    def servo_faults(self) -> dict[int, str]:
        return {i: f"{self.name(i)}: {', '.join(e)}" for i, e in self.hardware_errors.items()}

    def recover(self, servo_id: int) -> None:
        self.reboot(servo_id)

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
        if self.lost:
            return "error", f"lost: {self.lost_why}; the other joints hold"
        if self.hardware_errors:
            return "error", "; ".join(
                f"{self.name(i)}: {', '.join(e)} (torque is off on it; call reboot_servo)"
                for i, e in self.hardware_errors.items())
        return "ok", ""
