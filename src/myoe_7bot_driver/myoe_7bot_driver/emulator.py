"""A 7Bot V2 controller on a pseudo-terminal: the register file, first-order servo motion at
the speed registers' rate, forceless mode (a "hand" moves the arm), angle feedback frames at
register 82's rate, and real CRC16/MODBUS frames, so the driver talks to it byte for byte.

For tests it can corrupt the CRC of its next frames, stop answering, and hang up the
pseudo-terminal mid-run.

  ./myoe run myoe_7bot_driver sevenbot_emulator      prints the port to use
"""

from __future__ import annotations

import math
import sys

import numpy as np

from myoe_7bot_driver import sevenbot_protocol as proto
from myoe_robot_interface.pty_emulator import PtyEmulator, serve


class SevenBotEmulator(PtyEmulator):
    """The controller of one 7Bot. `port` is the device to open; `angles` are degrees."""

    def __init__(self, angles_deg: list[float] | None = None, time_constant_s: float = 0.08,
                 period_s: float = 0.002) -> None:
        self.registers = bytearray(proto.REGISTERS)
        self.angles = np.array(angles_deg if angles_deg is not None else [90.0] * proto.SERVOS,
                               np.float64)
        self.hand: np.ndarray | None = None  # forceless: a person holds the arm here
        self.tau = time_constant_s
        self.period_s = period_s
        self.parser = proto.FrameParser(requests=True)
        self.silent = False
        self.corrupt_frames = 0
        self.frames_sent = 0
        self._defaults()
        self._next_feedback = 0.0
        super().__init__("7bot emulator", period_s)

    def _defaults(self) -> None:
        r = self.registers
        r[proto.DEVICE_TYPE], r[proto.VERSION] = 7, 20  # 7Bot, firmware 2.0
        r[proto.MAC:proto.MAC + 6] = bytes([0x24, 0x0A, 0xC4, 0x00, 0x00, 0x07])
        r[proto.DEVICE_ID], r[proto.EEPROM_LOCK] = 1, 1
        r[proto.OFFSETS:proto.OFFSETS + proto.SERVOS] = bytes([proto.OFFSET_BIAS] * proto.SERVOS)
        r[proto.MOTOR_STATUS], r[proto.EFFECTOR] = proto.STATUS_SERVO, 1
        r[proto.ANGLES:proto.ANGLES + proto.SERVOS] = bytes(int(round(a)) for a in self.angles)
        r[proto.LOAD_FEEDBACK:proto.LOAD_FEEDBACK + proto.SERVOS] = bytes([128] * proto.SERVOS)
        self._update_feedback()

    # --- test hooks --------------------------------------------------------------------------

    def corrupt(self, frames: int = 1) -> None:
        """The next `frames` frames sent carry a wrong CRC."""
        self.corrupt_frames += frames

    @property
    def status(self) -> int:
        return self.registers[proto.MOTOR_STATUS]

    def targets(self) -> np.ndarray:
        return np.array(self.registers[proto.ANGLES:proto.ANGLES + proto.SERVOS], np.float64)

    # --- the controller ----------------------------------------------------------------------

    def respond(self, data: bytes, now: float) -> bytes:
        out = b"".join(self._answer(f) for f in self.parser.feed(data)) if data else b""
        return out + self._feedback(now)

    def advance(self, dt: float) -> None:
        status = self.registers[proto.MOTOR_STATUS]
        if status == proto.STATUS_FORCELESS:
            if self.hand is not None:
                self.angles += (self.hand - self.angles) * min(1.0, dt / 0.03)
        elif status == proto.STATUS_SERVO:
            speeds = np.array(self.registers[proto.SPEEDS:proto.SPEEDS + proto.SERVOS], float)
            vmax = np.where(speeds == 0, proto.MAX_SPEED_DEG_S, speeds * proto.SPEED_UNIT_DEG_S)
            move = (self.targets() - self.angles) * (1.0 - math.exp(-dt / self.tau))
            self.angles += np.clip(move, -vmax * dt, vmax * dt)
        self.angles = np.clip(self.angles, 0.0, 180.0)
        self._update_feedback()

    def _update_feedback(self) -> None:
        self.registers[proto.ANGLE_FEEDBACK:proto.ANGLE_FEEDBACK + proto.SERVOS] = bytes(
            int(round(a)) for a in self.angles)

    def _send(self, raw: bytes) -> bytes:
        self.frames_sent += 1
        if self.corrupt_frames > 0:
            self.corrupt_frames -= 1
            return raw[:-1] + bytes([raw[-1] ^ 0xFF])
        return raw

    def _answer(self, f: proto.Frame) -> bytes:
        if self.silent:
            return b""
        if f.kind == proto.READ and f.addr + f.count <= proto.REGISTERS:
            data = bytes(self.registers[f.addr:f.addr + f.count])
            return self._send(proto.frame(proto.READ, f.addr, data))
        if f.kind == proto.WRITE and self._writable(f.addr, f.count):
            self.registers[f.addr:f.addr + f.count] = f.data
        return b""  # writes are not answered in the V2 protocol

    def _writable(self, addr: int, count: int) -> bool:
        """RAM 28..82 and the load feedback rate; EEPROM 11..27 only when unlocked. (IK
        registers are stored but not solved here.)"""
        end = addr + count
        if addr >= proto.EEPROM_LOCK and end <= proto.ANGLE_FEEDBACK:
            return True
        if addr == proto.LOAD_FEEDBACK_RATE and count == 1:
            return True
        return proto.DEVICE_ID <= addr and end <= proto.EEPROM_LOCK \
            and not self.registers[proto.EEPROM_LOCK]

    def _feedback(self, now: float) -> bytes:
        rate = min(self.registers[proto.ANGLE_FEEDBACK_RATE], proto.MAX_FEEDBACK_HZ)
        if not rate or self.silent or now < self._next_feedback:
            return b""
        self._next_feedback = max(self._next_feedback + 1.0 / rate, now)
        data = bytes(self.registers[proto.ANGLE_FEEDBACK:proto.ANGLE_FEEDBACK + proto.SERVOS])
        return self._send(proto.frame(proto.FEEDBACK, proto.ANGLE_FEEDBACK, data))


def main(argv: list[str] | None = None) -> int:
    del argv
    emulator = SevenBotEmulator()
    return serve(emulator, f"7Bot controller on {emulator.port}\n  ./myoe run myoe_7bot_driver "
                 f"sevenbot_driver --ros-args -p port:={emulator.port}")


if __name__ == "__main__":
    sys.exit(main())
