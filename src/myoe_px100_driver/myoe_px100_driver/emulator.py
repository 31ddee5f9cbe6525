"""A Dynamixel Protocol 2.0 servo bus on a pseudo-terminal: XL430 control tables, first-order
joint dynamics, and real status packets (CRC, stuffing), so the driver talks to it byte for byte
as to a U2D2 with the PincherX-100's servos.

For tests it can drop a servo (it stops answering), corrupt the checksum of its next replies,
raise a servo hardware error (torque off, alert bit until a reboot), block a joint where it is
(an obstacle), let a "hand" move a servo with torque off (teaching), run on a clock the test
advances (simulated time: `clock=`), and hang up the pseudo-terminal mid-run.

  ./myoe run myoe_px100_driver px100_emulator [--ids 1 2 3 4 5]   prints the port to use
"""

from __future__ import annotations

import argparse
import math
import sys
import threading
import time
from collections.abc import Callable

from myoe_px100_driver import dynamixel_protocol as dxl
from myoe_px100_driver import xl430
from myoe_robot_interface.pty_emulator import PtyEmulator, serve

DEFAULT_IDS = (1, 2, 3, 4, 5)


class SimulatedClock:
    """A clock that stands still until `advance` is called: the emulator's joints then move by
    exactly that time, however late the test's thread runs."""

    def __init__(self) -> None:
        self.now = 0.0
        self._lock = threading.Lock()

    def __call__(self) -> float:
        with self._lock:
            return self.now

    def advance(self, seconds: float) -> None:
        with self._lock:
            self.now += seconds


class EmulatedServo:
    """One XL430: its control table and its motion."""

    def __init__(self, servo_id: int, position_rad: float = 0.0, time_constant_s: float = 0.05,
                 stops_rad: tuple[float, float] = (-math.pi, math.pi)) -> None:
        self.table = bytearray(xl430.TABLE_SIZE)
        self.tau = time_constant_s
        self.stops = stops_rad
        self.position = float(position_rad)  # rad, continuous
        self.velocity = 0.0
        self.hand: float | None = None  # a person holds the servo at this angle (torque off)
        self._defaults(servo_id)

    def _defaults(self, servo_id: int) -> None:
        for addr, size, value in (
                (xl430.MODEL_NUMBER_ADDR, 2, xl430.MODEL_NUMBER), (xl430.FIRMWARE_VERSION, 1, 46),
                (xl430.ID, 1, servo_id), (xl430.BAUD_RATE, 1, 3),
                (xl430.RETURN_DELAY_TIME, 1, 250), (xl430.OPERATING_MODE, 1, 3),
                (xl430.PWM_LIMIT, 2, xl430.PWM_MAX), (xl430.VELOCITY_LIMIT, 4, 265),
                (xl430.MAX_POSITION_LIMIT, 4, 4095), (xl430.MIN_POSITION_LIMIT, 4, 0),
                (xl430.STATUS_RETURN_LEVEL, 1, 2), (xl430.PRESENT_INPUT_VOLTAGE, 2, 120),
                (xl430.PRESENT_TEMPERATURE, 1, 32)):
            self.set(addr, size, value)
        # as on the servo, Goal PWM starts at the PWM Limit: torque on in PWM mode before the
        # goal is written drives the servo at its limit
        self.set(xl430.GOAL_PWM, 2, self.get(xl430.PWM_LIMIT, 2))
        self.set(xl430.GOAL_POSITION, 4, int(xl430.rad_to_ticks(self.position)))
        self._update_present()

    # --- registers ---------------------------------------------------------------------------

    def get(self, addr: int, size: int, signed: bool = False) -> int:
        value = int.from_bytes(self.table[addr:addr + size], "little")
        return xl430.signed(value, size) if signed else value

    def set(self, addr: int, size: int, value: int) -> None:
        self.table[addr:addr + size] = int(value & ((1 << 8 * size) - 1)).to_bytes(size, "little")

    @property
    def torque(self) -> bool:
        return bool(self.table[xl430.TORQUE_ENABLE])

    @property
    def mode(self) -> int:
        return self.table[xl430.OPERATING_MODE]

    def write(self, addr: int, data: bytes) -> int:
        """Write as the servo does; returns the status error number (0: done)."""
        end = addr + len(data)
        if not data or end > xl430.TABLE_SIZE:
            return dxl.ERR_DATA_LENGTH
        if addr < xl430.EEPROM_END and self.torque:
            return dxl.ERR_ACCESS  # EEPROM is locked while torque is on
        if end > xl430.GOAL_POSITION + 4:
            return dxl.ERR_ACCESS  # present values are read-only
        if addr <= xl430.TORQUE_ENABLE < end and data[xl430.TORQUE_ENABLE - addr] \
                and self.table[xl430.HARDWARE_ERROR_STATUS]:
            return dxl.ERR_RESULT_FAIL  # torque stays off until a reboot clears the error
        if addr <= xl430.GOAL_POSITION < end and self.mode == xl430.MODE_POSITION:
            goal = int.from_bytes(data[xl430.GOAL_POSITION - addr:][:4], "little", signed=True)
            if not self.get(xl430.MIN_POSITION_LIMIT, 4) <= goal \
                    <= self.get(xl430.MAX_POSITION_LIMIT, 4):
                return dxl.ERR_DATA_LIMIT
        was_on = self.torque
        self.table[addr:end] = data
        if self.torque and not was_on:  # torque on: hold where the arm is
            self.set(xl430.GOAL_POSITION, 4, int(xl430.rad_to_ticks(self.position)))
        return 0

    def reboot(self) -> None:
        eeprom = bytes(self.table[:xl430.EEPROM_END])
        servo_id = self.table[xl430.ID]
        self.table[:] = bytes(xl430.TABLE_SIZE)
        self._defaults(servo_id)
        self.table[:xl430.EEPROM_END] = eeprom
        self.set(xl430.GOAL_PWM, 2, self.get(xl430.PWM_LIMIT, 2))

    def fail(self, bit: int) -> None:
        """A hardware error (e.g. bit 5, overload): torque off, alert until reboot."""
        self.table[xl430.HARDWARE_ERROR_STATUS] |= 1 << bit
        self.table[xl430.TORQUE_ENABLE] = 0

    # --- motion ------------------------------------------------------------------------------

    def step(self, dt: float) -> None:
        before = self.position
        if not self.torque:
            if self.hand is not None:
                self.position += (self.hand - self.position) * min(1.0, dt / 0.03)
        elif self.mode == xl430.MODE_PWM:
            pwm = self.get(xl430.GOAL_PWM, 2, signed=True)
            limit = self.get(xl430.PWM_LIMIT, 2)
            self.position += max(-limit, min(limit, pwm)) / xl430.PWM_MAX \
                * xl430.NO_LOAD_SPEED * dt
        elif self.mode in (xl430.MODE_POSITION, xl430.MODE_EXTENDED_POSITION):
            goal = float(xl430.ticks_to_rad(self.get(xl430.GOAL_POSITION, 4, signed=True)))
            profile = self.get(xl430.PROFILE_VELOCITY, 4)
            vmax = (profile or self.get(xl430.VELOCITY_LIMIT, 4)) * xl430.VELOCITY_UNIT
            # the PWM Limit caps the motor's output in every mode: at most that share of the
            # no-load speed (and of the stall torque)
            vmax = min(vmax, self.get(xl430.PWM_LIMIT, 2) / xl430.PWM_MAX * xl430.NO_LOAD_SPEED)
            move = (goal - self.position) * (1.0 - math.exp(-dt / self.tau))  # first order
            self.position += max(-vmax * dt, min(vmax * dt, move))
        self.position = max(self.stops[0], min(self.stops[1], self.position))
        self.velocity = (self.position - before) / dt if dt > 0 else 0.0
        self._update_present()

    def _update_present(self) -> None:
        ticks = int(xl430.rad_to_ticks(self.position))
        self.set(xl430.PRESENT_POSITION, 4, ticks)
        self.set(xl430.PRESENT_VELOCITY, 4, int(round(self.velocity / xl430.VELOCITY_UNIT)))
        if self.torque and self.mode == xl430.MODE_PWM:
            load = self.get(xl430.GOAL_PWM, 2, signed=True) * 1000 // xl430.PWM_MAX
        elif self.torque:
            load = (self.get(xl430.GOAL_POSITION, 4, signed=True) - ticks) * 4
        else:
            load = 0
        self.set(xl430.PRESENT_LOAD, 2, max(-1000, min(1000, load)))
        self.set(xl430.MOVING, 1, int(abs(self.velocity) > 0.01))


class DynamixelBusEmulator(PtyEmulator):
    """Servos on one pseudo-terminal, answered by a thread. `port` is the device to open."""

    def __init__(self, positions: dict[int, float] | None = None, time_constant_s: float = 0.05,
                 stops: dict[int, tuple[float, float]] | None = None,
                 period_s: float = 0.002, clock: Callable[[], float] = time.monotonic) -> None:
        """`clock` (seconds) drives the joints' motion: the default is real time; a test may
        pass a simulated clock (`SimulatedClock`) and advance it between bus transactions."""
        positions = positions if positions is not None else {i: 0.0 for i in DEFAULT_IDS}
        stops = stops or {}
        self.servos = {i: EmulatedServo(i, p, time_constant_s, stops.get(i, (-math.pi, math.pi)))
                       for i, p in positions.items()}
        self.missing: set[int] = set()
        self.corrupt_replies = 0
        self.parser = dxl.PacketParser(keep_faulty=True)
        self.packets = 0
        super().__init__("dynamixel emulator", period_s, clock)

    # --- test hooks --------------------------------------------------------------------------

    def drop(self, servo_id: int) -> None:
        """The servo stops answering (unplugged, unpowered, wrong ID)."""
        self.missing.add(servo_id)

    def plug(self, servo_id: int) -> None:
        """A dropped servo answers again, as after a power cycle: its RAM back at the defaults
        (torque off, the goal at its present position), its EEPROM kept."""
        with self.lock:
            self.servos[servo_id].reboot()
            self.missing.discard(servo_id)

    def block(self, servo_id: int) -> None:
        """An obstacle holds the joint where it is: it moves no more, whatever its goal."""
        with self.lock:
            servo = self.servos[servo_id]
            servo.stops = (servo.position, servo.position)

    def corrupt(self, replies: int = 1) -> None:
        """The next `replies` status packets carry a wrong checksum."""
        self.corrupt_replies += replies

    # --- the bus -----------------------------------------------------------------------------

    def advance(self, dt: float) -> None:
        for servo in self.servos.values():
            servo.step(dt)

    def respond(self, data: bytes, now: float) -> bytes:
        return b"".join(self._answer(p) for p in self.parser.feed(data)) if data else b""

    def _status(self, servo_id: int, error: int = 0, data: bytes = b"") -> bytes:
        servo = self.servos[servo_id]
        if servo.table[xl430.HARDWARE_ERROR_STATUS]:
            error |= dxl.ALERT
        raw = bytearray(dxl.status_packet(servo_id, error, data))
        if self.corrupt_replies > 0:
            self.corrupt_replies -= 1
            raw[-1] ^= 0xFF
        return bytes(raw)

    def _present(self, servo_id: int) -> bool:
        return servo_id in self.servos and servo_id not in self.missing

    def _answer(self, packet: dxl.Packet) -> bytes:
        self.packets += 1
        sid, params = packet.servo_id, packet.params
        if packet.fault:
            return self._status(sid, dxl.ERR_CRC) if self._present(sid) and \
                packet.fault == "checksum mismatch" else b""
        if sid == dxl.BROADCAST_ID:
            return self._broadcast(packet)
        if not self._present(sid):
            return b""
        servo = self.servos[sid]
        if packet.instruction == dxl.PING:
            return self._status(sid, 0, dxl.u16(xl430.MODEL_NUMBER) + bytes([46]))
        if packet.instruction == dxl.READ and len(params) == 4:
            addr, size = params[0] | params[1] << 8, params[2] | params[3] << 8
            if addr + size > xl430.TABLE_SIZE:
                return self._status(sid, dxl.ERR_DATA_LENGTH)
            return self._status(sid, 0, bytes(servo.table[addr:addr + size]))
        if packet.instruction == dxl.WRITE and len(params) > 2:
            return self._status(sid, servo.write(params[0] | params[1] << 8, params[2:]))
        if packet.instruction == dxl.REBOOT:
            servo.reboot()
            return self._status(sid)
        return self._status(sid, dxl.ERR_INSTRUCTION)

    def _broadcast(self, packet: dxl.Packet) -> bytes:
        params = packet.params
        if packet.instruction == dxl.PING:
            return b"".join(self._status(i, 0, dxl.u16(xl430.MODEL_NUMBER) + bytes([46]))
                            for i in sorted(self.servos) if self._present(i))
        if len(params) < 4:
            return b""
        addr, size = params[0] | params[1] << 8, params[2] | params[3] << 8
        if packet.instruction == dxl.SYNC_READ:
            return b"".join(self._status(i, 0, bytes(self.servos[i].table[addr:addr + size]))
                            for i in params[4:] if self._present(i))
        if packet.instruction == dxl.SYNC_WRITE:
            body = params[4:]
            for k in range(0, len(body) - size, size + 1):
                if self._present(body[k]):
                    self.servos[body[k]].write(addr, bytes(body[k + 1:k + 1 + size]))
        return b""


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Emulated PincherX-100 servo bus (Dynamixel "
                                     "Protocol 2.0) on a pseudo-terminal.")
    parser.add_argument("--ids", type=int, nargs="+", default=list(DEFAULT_IDS))
    parser.add_argument("--time-constant", type=float, default=0.05, help="joint lag (s)")
    args = parser.parse_args([a for a in (sys.argv[1:] if argv is None else argv)
                              if a != "--ros-args"])
    emulator = DynamixelBusEmulator({i: 0.0 for i in args.ids}, args.time_constant)
    return serve(emulator, f"Dynamixel bus with servos {args.ids} on {emulator.port}\n"
                 f"  ./myoe run myoe_px100_driver px100_driver --ros-args "
                 f"-p port:={emulator.port}")


if __name__ == "__main__":
    sys.exit(main())
