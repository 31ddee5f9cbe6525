"""Dynamixel Protocol 2.0 packets, byte for byte: CRC-16 (polynomial 0x8005), byte stuffing,
instruction and status packets, and a stream parser. Pure Python; the emulator speaks it, and
the tests check the driver's wire bytes with it.

  packet = FF FF FD 00 | id | len_lo len_hi | instruction | params (stuffed) | crc_lo crc_hi
  len    = bytes after the length field: instruction + stuffed params + 2 (CRC)
  CRC    = over every byte before it, header included, after stuffing
  stuffing: inside instruction + params, every FF FF FD gets one more FD (FF FF FD FD)
"""

from __future__ import annotations

import dataclasses

HEADER = b"\xff\xff\xfd\x00"
BROADCAST_ID = 0xFE

PING, READ, WRITE, REBOOT, STATUS, SYNC_READ, SYNC_WRITE = 0x01, 0x02, 0x03, 0x08, 0x55, 0x82, 0x83

# The error field of a status packet: a number in bits 0-6, the hardware alert in bit 7.
ERR_RESULT_FAIL, ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_DATA_LENGTH = 1, 2, 3, 4, 5
ERR_DATA_LIMIT, ERR_ACCESS, ALERT = 6, 7, 0x80


def _crc_table() -> list[int]:
    table = []
    for byte in range(256):
        crc = byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
        table.append(crc & 0xFFFF)
    return table


_TABLE = _crc_table()


def crc16(data: bytes) -> int:
    """Dynamixel's CRC-16: polynomial 0x8005, initial value 0, not reflected."""
    crc = 0
    for byte in data:
        crc = ((crc << 8) ^ _TABLE[((crc >> 8) ^ byte) & 0xFF]) & 0xFFFF
    return crc


def stuff(body: bytes) -> bytes:
    """Insert FD after every FF FF FD of the instruction + parameters."""
    out = bytearray()
    for byte in body:
        out.append(byte)
        if byte == 0xFD and out[-3:-1] == b"\xff\xff" and len(out) >= 3:
            out.append(0xFD)
    return bytes(out)


class FramingError(ValueError):
    """A packet body holds FF FF FD without the stuffing FD: a servo reads a new header there."""


def unstuff(body: bytes) -> bytes:
    """Remove the FD that stuffing added; FramingError for an unstuffed FF FF FD."""
    out = bytearray()
    i = 0
    while i < len(body):
        out.append(body[i])
        if body[i] == 0xFD and len(out) >= 3 and out[-3:-1] == b"\xff\xff":
            if i + 1 < len(body) and body[i + 1] == 0xFD:
                i += 1  # the stuffing byte
            else:
                raise FramingError(f"FF FF FD inside a packet body at byte {i} without "
                                   "stuffing")
        i += 1
    return bytes(out)


def packet(servo_id: int, instruction: int, params: bytes = b"") -> bytes:
    """One complete packet (instruction or, with STATUS, status) with stuffing and CRC."""
    body = stuff(bytes([instruction]) + bytes(params))
    length = len(body) + 2
    head = HEADER + bytes([servo_id, length & 0xFF, length >> 8]) + body
    crc = crc16(head)
    return head + bytes([crc & 0xFF, crc >> 8])


def status_packet(servo_id: int, error: int = 0, params: bytes = b"") -> bytes:
    return packet(servo_id, STATUS, bytes([error]) + bytes(params))


def u16(value: int) -> bytes:
    return int(value & 0xFFFF).to_bytes(2, "little")


def u32(value: int) -> bytes:
    return int(value & 0xFFFFFFFF).to_bytes(4, "little")


def ping_packet(servo_id: int) -> bytes:
    return packet(servo_id, PING)


def read_packet(servo_id: int, address: int, length: int) -> bytes:
    return packet(servo_id, READ, u16(address) + u16(length))


def write_packet(servo_id: int, address: int, data: bytes) -> bytes:
    return packet(servo_id, WRITE, u16(address) + bytes(data))


def sync_write_packet(address: int, length: int, values: dict[int, bytes]) -> bytes:
    params = u16(address) + u16(length)
    for servo_id, data in values.items():
        if len(data) != length:
            raise ValueError(f"servo {servo_id}: {len(data)} bytes for a {length}-byte write")
        params += bytes([servo_id]) + bytes(data)
    return packet(BROADCAST_ID, SYNC_WRITE, params)


def sync_read_packet(address: int, length: int, servo_ids: list[int]) -> bytes:
    return packet(BROADCAST_ID, SYNC_READ, u16(address) + u16(length) + bytes(servo_ids))


@dataclasses.dataclass(frozen=True)
class Packet:
    """A parsed packet: for a status packet `instruction` is STATUS and params[0] the error."""

    servo_id: int
    instruction: int
    params: bytes
    fault: str = ""  # why the packet is unusable ("": it is fine)

    @property
    def error(self) -> int:
        return self.params[0] if self.instruction == STATUS and self.params else 0

    @property
    def data(self) -> bytes:
        return self.params[1:] if self.instruction == STATUS else self.params


class PacketParser:
    """Split a byte stream into packets. Checksum and framing failures are counted
    (`crc_errors`, `framing_errors`) and returned with `fault` set only when `keep_faulty`
    (a servo answers a bad checksum); the parser resynchronises on the next header."""

    MAX_LENGTH = 1024

    def __init__(self, keep_faulty: bool = False) -> None:
        self.buffer = bytearray()
        self.keep_faulty = keep_faulty
        self.crc_errors = 0
        self.framing_errors = 0

    def feed(self, data: bytes) -> list[Packet]:
        self.buffer += data
        packets = []
        while True:
            start = self.buffer.find(HEADER)
            if start < 0:
                del self.buffer[:max(0, len(self.buffer) - 3)]  # keep a possible header start
                return packets
            del self.buffer[:start]
            if len(self.buffer) < 7:
                return packets
            length = self.buffer[5] | self.buffer[6] << 8
            if length < 3 or length > self.MAX_LENGTH:
                del self.buffer[:1]
                continue
            if len(self.buffer) < 7 + length:
                return packets
            raw = bytes(self.buffer[:7 + length])
            del self.buffer[:7 + length]
            parsed = self._decode(raw)
            if not parsed.fault or self.keep_faulty:
                packets.append(parsed)

    def _decode(self, raw: bytes) -> Packet:
        servo_id = raw[4]
        if crc16(raw[:-2]) != (raw[-2] | raw[-1] << 8):
            self.crc_errors += 1
            return Packet(servo_id, 0, b"", fault="checksum mismatch")
        try:
            body = unstuff(raw[7:-2])
        except FramingError as err:
            self.framing_errors += 1
            return Packet(servo_id, 0, b"", fault=str(err))
        return Packet(servo_id, body[0], body[1:])
