"""Dynamixel Protocol 2.0 packets byte for byte: the examples of the ROBOTIS e-Manual, CRC,
byte stuffing, and a parser that rejects corrupted and unstuffed packets."""

import pytest

from myoe_px100_driver import dynamixel_protocol as dxl
from myoe_px100_driver import xl430


def h(text: str) -> bytes:
    return bytes.fromhex(text)


@pytest.mark.parametrize("built, expected", [
    # e-Manual, Protocol 2.0 examples
    (dxl.ping_packet(1), "FF FF FD 00 01 03 00 01 19 4E"),
    (dxl.status_packet(1, 0, h("06 04 26")), "FF FF FD 00 01 07 00 55 00 06 04 26 65 5D"),
    (dxl.read_packet(1, 132, 4), "FF FF FD 00 01 07 00 02 84 00 04 00 1D 15"),
    (dxl.write_packet(1, 116, dxl.u32(512)), "FF FF FD 00 01 09 00 03 74 00 00 02 00 00 CA 89"),
    (dxl.sync_read_packet(132, 4, [1, 2]), "FF FF FD 00 FE 09 00 82 84 00 04 00 01 02 CE FA"),
    (dxl.sync_write_packet(116, 4, {1: dxl.u32(150), 2: dxl.u32(170)}),
     "FF FF FD 00 FE 11 00 83 74 00 04 00 01 96 00 00 00 02 AA 00 00 00 82 87"),
])
def test_packets_match_the_manual(built, expected):
    assert built == h(expected)


def test_stuffing_adds_and_removes_one_fd():
    body = h("03 74 00 FF FF FD FF 00")
    stuffed = dxl.stuff(body)
    assert stuffed == h("03 74 00 FF FF FD FD FF 00")
    assert dxl.unstuff(stuffed) == body
    with pytest.raises(dxl.FramingError):
        dxl.unstuff(body)  # an unstuffed FF FF FD reads as a new header


def test_a_stuffed_packet_counts_the_extra_byte_and_parses_back():
    raw = dxl.write_packet(3, 116, dxl.u32(-131073))  # bytes FF FF FD FF
    assert h("FF FF FD FD FF") in raw and raw[5] == 10  # length includes the stuffing
    (packet,) = dxl.PacketParser().feed(raw)
    assert packet.servo_id == 3 and packet.params == h("74 00") + dxl.u32(-131073)


def test_parser_rejects_bad_checksums_and_resynchronises():
    good = dxl.status_packet(2, 0, h("10 20"))
    bad = bytearray(dxl.status_packet(1, 0, h("00")))
    bad[-1] ^= 0x01
    parser = dxl.PacketParser()
    packets = parser.feed(b"\x00\x13" + bytes(bad) + good[:5])
    packets += parser.feed(good[5:])
    assert [(p.servo_id, p.error, p.data) for p in packets] == [(2, 0, h("10 20"))]
    assert parser.crc_errors == 1


def test_parser_keeps_faulty_packets_when_asked():
    bad = bytearray(dxl.ping_packet(4))
    bad[-2] ^= 0x40
    (packet,) = dxl.PacketParser(keep_faulty=True).feed(bytes(bad))
    assert packet.servo_id == 4 and packet.fault == "checksum mismatch"


def test_ticks_and_radians():
    assert xl430.rad_to_ticks(0.0) == 2048
    assert xl430.rad_to_ticks(3.14159265) == 4096
    assert xl430.ticks_to_rad(1024) == pytest.approx(-3.14159265 / 2)
    assert xl430.signed(0xFFFFFFFF, 4) == -1 and xl430.signed(0x7FFF, 2) == 0x7FFF
    assert xl430.hardware_errors(0b100100) == ["overheating", "overload"]
