"""The 7Bot V2 serial protocol, byte for byte (firmware V2, the maker's Arm7Bot library 2.x):

  frame = AA 77 | type | addr | len | data (len bytes) | crc_lo crc_hi
  CRC16/MODBUS (reflected polynomial 0xA001, initial 0xFFFF) over every byte before it.

  type 03 read:     host -> arm  AA 77 03 addr n crc     (no data: n registers are asked for)
                    arm -> host  AA 77 03 addr n d0..dn-1 crc
  type 04 write:    host -> arm  AA 77 04 addr n d0..dn-1 crc   (no answer)
  type 05 feedback: arm -> host  AA 77 05 83 7 a0..a6 crc       (angles, at register 82's rate)

Registers are one byte each; angles are whole degrees 0-180. Pure Python (emulator and driver).
"""

from __future__ import annotations

import dataclasses

HEADER = b"\xaa\x77"
READ, WRITE, FEEDBACK = 0x03, 0x04, 0x05
SERVOS = 7  # 6 joints and the end effector

# registers
DEVICE_TYPE, VERSION, MAC = 0, 1, 2
DEVICE_ID, BAUD_RATE, OFFSETS = 11, 12, 13      # offsets: value - 128, one per servo
EEPROM_LOCK, MOTOR_STATUS, EFFECTOR, VACUUM = 28, 29, 30, 31
SPEEDS, TIMES, ANGLES = 32, 39, 46               # one per servo each
ANGLE_FEEDBACK_RATE, ANGLE_FEEDBACK = 82, 83     # Hz (0-50); 7 angles
LOAD_FEEDBACK_RATE, LOAD_FEEDBACK = 90, 91       # Hz; 7 loads (value - 128, -30..30)
REGISTERS = 128

STATUS_PROTECTION, STATUS_SERVO, STATUS_FORCELESS = 0, 1, 2
SPEED_UNIT_DEG_S = 1.9   # speed register unit; 0 = the maximum, 190 deg/s
MAX_SPEED_DEG_S = 190.0
MAX_FEEDBACK_HZ = 50
OFFSET_BIAS = 128


def crc16_modbus(data: bytes) -> int:
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return crc


def frame(kind: int, addr: int, data: bytes = b"", count: int | None = None) -> bytes:
    """One frame; `count` is the len field (default len(data); a read request sends it with
    no data)."""
    count = len(data) if count is None else count
    if not (0 <= addr < 256 and 0 <= count < 256):
        raise ValueError(f"register address {addr} or count {count} does not fit a byte")
    body = HEADER + bytes([kind, addr, count]) + bytes(data)
    crc = crc16_modbus(body)
    return body + bytes([crc & 0xFF, crc >> 8])


def read_request(addr: int, count: int) -> bytes:
    return frame(READ, addr, count=count)


def write_request(addr: int, values: bytes) -> bytes:
    if not values:
        raise ValueError("a write needs at least one value")
    return frame(WRITE, addr, bytes(values))


@dataclasses.dataclass(frozen=True)
class Frame:
    kind: int
    addr: int
    count: int
    data: bytes


class FrameParser:
    """Split a byte stream into frames. `requests=True` parses what the arm receives (read
    requests carry no data); False parses what the host receives. Frames with a wrong CRC are
    dropped and counted in `crc_errors`; the parser resynchronises on the next header."""

    def __init__(self, requests: bool) -> None:
        self.requests = requests
        self.buffer = bytearray()
        self.crc_errors = 0
        self.frames = 0

    def _data_length(self, kind: int, count: int) -> int:
        return 0 if self.requests and kind == READ else count

    def feed(self, data: bytes) -> list[Frame]:
        self.buffer += data
        out = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                del self.buffer[:max(0, len(self.buffer) - 1)]
                return out
            del self.buffer[:start]
            if len(self.buffer) < 5:
                return out
            kind, addr, count = self.buffer[2], self.buffer[3], self.buffer[4]
            if kind not in (READ, WRITE, FEEDBACK):
                del self.buffer[:1]
                continue
            total = 5 + self._data_length(kind, count) + 2
            if len(self.buffer) < total:
                return out
            raw = bytes(self.buffer[:total])
            if crc16_modbus(raw[:-2]) != (raw[-2] | raw[-1] << 8):
                self.crc_errors += 1
                del self.buffer[:1]  # a header inside the bad frame may start a good one
                continue
            del self.buffer[:total]
            self.frames += 1
            out.append(Frame(kind, addr, count, raw[5:-2]))
