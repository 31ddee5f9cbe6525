"""The 7Bot as a `RobotBackend`: six joints and the end effector on one serial line (V2
protocol, 115200 baud). Angles stream in as feedback frames; targets go out as one write of the
seven angle registers; torque off is the forceless mode (for teaching). ROS-free.

Joint radians <-> servo degrees: deg = zero_deg + direction * degrees(rad), per joint from the
robot YAML (the arm's offsets; the firmware's own calibration offsets, registers 13-19, are
read at start-up and reported, not changed).
"""

from __future__ import annotations

import dataclasses
import math
import queue
import threading
import time
from typing import Any

import numpy as np
import serial

from myoe_7bot_driver import sevenbot_protocol as proto
from myoe_robot_interface.hardware.backend import JointReading, RobotBackend, SerialFault

CAUSES = ("check the arm's power supply, the USB cable, that the port is the 7Bot's and no "
          "other program holds it, the baud rate (115200), and that the arm runs the V2 "
          "firmware (the 2016 Arduino Due firmware speaks another protocol)")
CORRUPTION_CAUSES = ("the arm answers, but its frames arrive damaged (bad CRC): check the USB "
                     "cable and its connector, keep it away from the servos' power lines, and "
                     "check that nothing else writes to the port")
LINK_ERRORS = (serial.SerialException, OSError, TypeError)


class SevenBotArm(RobotBackend):
    """Open with `connect()`; every method raises SerialFault."""

    def __init__(self, config: dict[str, Any], port: str, baud_rate: int = 115200,
                 retries: int = 3, feedback_rate_hz: int = 50, reply_timeout_s: float = 0.1,
                 feedback_timeout_s: float = 0.3) -> None:
        self.limits = config["limits"]
        if self.limits.size != proto.SERVOS:
            raise ValueError(f"a 7Bot config needs {proto.SERVOS} joints (6 and the end "
                             f"effector), got {self.limits.size}")
        if not 1 <= feedback_rate_hz <= proto.MAX_FEEDBACK_HZ:
            raise ValueError(f"feedback_rate_hz must be in 1..{proto.MAX_FEEDBACK_HZ}")
        self.zero_deg = np.array([float(j.get("zero_deg", 90.0)) for j in config["joints"]])
        self.direction = np.array([float(j.get("direction", 1.0)) for j in config["joints"]])
        self.port, self.baud_rate, self.retries = port, baud_rate, retries
        self.feedback_rate_hz = feedback_rate_hz
        self.reply_timeout_s = reply_timeout_s
        # feedback older than this is stale (then read() polls): three frames' worth at least
        self.feedback_timeout_s = max(feedback_timeout_s, 3.0 / feedback_rate_hz)
        self.stats = {"frames": 0, "crc_errors": 0, "retries": 0, "errors": 0, "polls": 0}
        self.torque_on = False
        self.lost = False  # the arm stopped answering on a port still open: until rearm()
        self.parser = proto.FrameParser(requests=False)
        self.firmware: dict[str, str] = {}
        self._serial: serial.Serial | None = None
        self._replies: queue.Queue[proto.Frame] = queue.Queue()
        self._lock = threading.Lock()       # feedback state
        self._io_lock = threading.RLock()   # one request at a time
        self._angles: np.ndarray | None = None
        self._velocity = np.zeros(proto.SERVOS)
        self._stamp = 0.0
        self._link_error = ""
        self._stop = threading.Event()
        self._reader: threading.Thread | None = None

    # --- units -------------------------------------------------------------------------------

    def to_degrees(self, rad: np.ndarray) -> np.ndarray:
        return self.zero_deg + self.direction * np.degrees(np.asarray(rad, np.float64))

    def to_radians(self, deg: np.ndarray) -> np.ndarray:
        return np.radians((np.asarray(deg, np.float64) - self.zero_deg) * self.direction)

    # --- start-up ----------------------------------------------------------------------------

    def connect(self) -> None:
        try:
            self._serial = serial.Serial(self.port, self.baud_rate, timeout=0.02)
        except LINK_ERRORS as err:
            raise SerialFault(f"cannot open {self.port}: {err} ({CAUSES}; on Linux the user "
                              "needs the 'dialout' group)", link_lost=True) from None
        self._reader = threading.Thread(target=self._read_loop, name="7bot reader", daemon=True)
        self._reader.start()
        try:
            kind, version = self.read_registers(proto.DEVICE_TYPE, 2)
        except SerialFault as err:
            raise SerialFault(f"the 7Bot on {self.port} does not answer ({err}): {CAUSES}",
                              link_lost=err.link_lost) from None
        offsets = self.read_registers(proto.OFFSETS, proto.SERVOS)
        self.firmware = {"device_type": str(kind), "version": f"{version / 10:.1f}",
                         "firmware_offsets_deg": ",".join(str(o - proto.OFFSET_BIAS)
                                                          for o in offsets)}
        speeds = np.ceil(np.degrees(self.limits.max_velocity) / proto.SPEED_UNIT_DEG_S)
        speeds = np.where(np.isfinite(speeds), np.clip(speeds, 1, 100), 0).astype(int)
        self.write_registers(proto.SPEEDS, bytes(speeds.tolist()))
        self.write_registers(proto.ANGLE_FEEDBACK_RATE, bytes([self.feedback_rate_hz]))
        self.set_torque(True)

    # --- the control loop --------------------------------------------------------------------

    def read(self) -> JointReading:
        """The latest angles; an arm that stops answering on a port still there is lost as a
        whole (NaN, every joint) until rearm(), once its feedback comes again."""
        self._check_link()
        with self._lock:
            fresh = self._angles is not None and \
                time.monotonic() - self._stamp <= self.feedback_timeout_s
        if not fresh:  # feedback stopped (or a corrupted frame): ask directly
            self.stats["polls"] += 1
            try:
                self._store_angles(self.read_registers(proto.ANGLE_FEEDBACK, proto.SERVOS))
            except SerialFault as err:
                if err.link_lost or self._angles is None:
                    raise
                self.lost = True
                everything = tuple(range(proto.SERVOS))
                return JointReading(position=np.full(proto.SERVOS, np.nan),
                                    velocity=np.full(proto.SERVOS, np.nan),
                                    effort=np.full(proto.SERVOS, np.nan), lost=everything)
        with self._lock:
            reading = JointReading(position=self.to_radians(self._angles),
                                   velocity=np.radians(self._velocity * self.direction),
                                   effort=np.zeros(proto.SERVOS), stamp=self._stamp)
        if not self.lost:
            return reading
        everything = tuple(range(proto.SERVOS))  # it answers again: lost until re-armed
        return dataclasses.replace(reading, position=np.full(proto.SERVOS, np.nan),
                                   lost=everything, back=everything)

    def rearm(self) -> list[int]:
        """The arm answers again: servo mode holding its present angles (as at connect) when
        it had torque, else forceless."""
        self.lost = False
        self.set_torque(self.torque_on)
        return list(range(proto.SERVOS))

    def write(self, targets: np.ndarray) -> None:
        degrees = np.clip(np.rint(self.to_degrees(targets)), 0, 180).astype(int)
        self.write_registers(proto.ANGLES, bytes(degrees.tolist()))

    def set_torque(self, enabled: bool) -> None:
        """Servo mode holding the present angles, or forceless; confirmed by reading back."""
        if enabled:
            self.write(self.read().position)
        status = proto.STATUS_SERVO if enabled else proto.STATUS_FORCELESS
        for attempt in range(self.retries + 1):
            self.write_registers(proto.MOTOR_STATUS, bytes([status]))
            if self.read_registers(proto.MOTOR_STATUS, 1)[0] == status:
                self.torque_on = enabled
                return
            self.note_retry(f"motor status {status} did not stick; retry {attempt + 1}")
        raise SerialFault(f"the 7Bot did not take motor status {status}")

    # --- registers ---------------------------------------------------------------------------

    def read_registers(self, addr: int, count: int) -> bytes:
        """Read `count` registers, retrying lost or corrupted replies."""
        with self._io_lock:
            damaged = self.parser.crc_errors
            for attempt in range(self.retries + 1):
                while not self._replies.empty():
                    self._replies.get_nowait()
                self._send(proto.read_request(addr, count))
                deadline = time.monotonic() + self.reply_timeout_s
                while (left := deadline - time.monotonic()) > 0:
                    try:
                        reply = self._replies.get(timeout=left)
                    except queue.Empty:
                        break
                    if reply.addr == addr and reply.count == count:
                        return reply.data
                self._check_link()
                if attempt < self.retries:
                    self.note_retry(f"no reply to a read of registers {addr}..{addr + count - 1}"
                                    f"; retry {attempt + 1}/{self.retries}")
            self.stats["errors"] += 1
            damaged = self.parser.crc_errors - damaged
            raise SerialFault(f"no reply to a read of registers {addr}..{addr + count - 1} "
                              f"after {self.retries + 1} tries: " + (
                                  f"{damaged} damaged frame(s) meanwhile; {CORRUPTION_CAUSES}"
                                  if damaged else f"the arm is silent; {CAUSES}"))

    def write_registers(self, addr: int, values: bytes) -> None:
        with self._io_lock:
            self._send(proto.write_request(addr, values))

    def _send(self, raw: bytes) -> None:
        self._check_link()
        try:
            self._serial.write(raw)
        except LINK_ERRORS as err:
            self._link_error = f"write failed: {err}"
            self._check_link()

    def _check_link(self) -> None:
        if self._link_error:
            self.stats["errors"] += 1
            raise SerialFault(f"serial link to {self.port} lost: {self._link_error}",
                              link_lost=True)

    # --- the reader thread -------------------------------------------------------------------

    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                data = self._serial.read(max(1, self._serial.in_waiting))
            except LINK_ERRORS as err:
                if not self._stop.is_set():
                    self._link_error = f"read failed: {err}"
                return
            for f in self.parser.feed(data) if data else ():
                self.stats["frames"] += 1
                if f.kind == proto.FEEDBACK and f.addr == proto.ANGLE_FEEDBACK \
                        and f.count == proto.SERVOS:
                    self._store_angles(f.data)
                elif f.kind == proto.READ:
                    self._replies.put(f)
            self.stats["crc_errors"] = self.parser.crc_errors

    def _store_angles(self, data: bytes) -> None:
        angles = np.array(list(data), np.float64)
        now = time.monotonic()
        with self._lock:
            if self._angles is not None and now > self._stamp:
                raw = (angles - self._angles) / (now - self._stamp)
                self._velocity += 0.3 * (raw - self._velocity)  # smooth 1-degree steps
            self._angles, self._stamp = angles, now

    def close(self) -> None:
        if self._serial is None:
            return
        if not self._link_error:
            try:
                self.write_registers(proto.ANGLE_FEEDBACK_RATE, bytes([0]))
            except SerialFault:
                pass
        self._stop.set()
        if self._reader is not None:
            self._reader.join(timeout=1.0)
        try:
            self._serial.close()
        except LINK_ERRORS:
            pass
        self._serial = None

    def health(self) -> tuple[str, str]:
        if self.lost:
            return "error", "the arm does not answer (power? cable?); it is re-armed once it does"
        return "ok", ""

    def info(self) -> dict[str, str]:
        return dict(self.firmware, port=self.port, baud_rate=str(self.baud_rate),
                    feedback_rate_hz=str(self.feedback_rate_hz))


def degrees_per_tick(rate_hz: float, velocity_rad_s: float) -> float:
    """How far (degrees) a joint at `velocity_rad_s` moves in one tick: angles are whole
    degrees, so a speed limit below 1 degree per tick rounds to a standstill."""
    return math.degrees(velocity_rad_s) / rate_hz
