"""The driver's Dynamixel bus (dynamixel-sdk underneath) against the emulated servo bus on a
pseudo-terminal: ping, read, write, sync read and write, stuffing, checksums, missing servos."""

import time

import pytest
from dynamixel_sdk import protocol2_packet_handler as p2

from myoe_px100_driver import dynamixel_protocol as dxl
from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import (
    DynamixelBus,
    DynamixelError,
    StuffingPacketHandler,
    _tally,
)
from myoe_px100_driver.emulator import DynamixelBusEmulator

IDS = [1, 2, 3, 4, 5]
# The emulator is a thread of this process: on a loaded CI machine it can miss the SDK's
# 34 ms reply window, which the tests here are not about
LATENCY_MS = 50.0


def wait_for(condition, timeout=1.0):
    """A sync write has no answer: give the emulator's thread time to take it."""
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.005)
    return condition()


@pytest.fixture
def emulator():
    emu = DynamixelBusEmulator({1: 0.0, 2: 0.5, 3: -0.5, 4: 1.0, 5: 0.0})
    yield emu
    emu.close()


@pytest.fixture
def bus(emulator):
    bus = DynamixelBus(emulator.port, 1_000_000, retries=2, latency_ms=LATENCY_MS)
    bus.open()
    yield bus
    bus.close()


def test_ping_read_write(bus, emulator):
    assert [bus.ping(i) for i in IDS] == [xl430.MODEL_NUMBER] * 5
    assert bus.read(2, xl430.PRESENT_POSITION, 4) == xl430.rad_to_ticks(0.5)
    bus.write(2, xl430.PROFILE_VELOCITY, 4, 77)
    assert bus.read(2, xl430.PROFILE_VELOCITY, 4) == 77
    assert emulator.servos[2].get(xl430.PROFILE_VELOCITY, 4) == 77
    assert not bus.low_latency  # a pseudo-terminal refuses the ioctl; the bus goes on


def test_a_refused_write_names_the_servo(bus):
    bus.write(4, xl430.TORQUE_ENABLE, 1, 1)
    with pytest.raises(DynamixelError, match="servo 4 refused.*not available") as err:
        bus.write(4, xl430.OPERATING_MODE, 1, xl430.MODE_PWM)  # EEPROM with torque on
    assert err.value.servo_id == 4 and not err.value.link_lost


def test_sync_read_and_sync_write(bus, emulator):
    data = bus.sync_read(xl430.PRESENT_POSITION, 4, IDS)
    assert {i: int.from_bytes(d, "little") for i, d in data.items()} == {
        i: int(xl430.rad_to_ticks(s.position)) for i, s in emulator.servos.items()}
    for i in IDS:
        bus.write(i, xl430.TORQUE_ENABLE, 1, 1)
    goals = {1: 2148, 2: 2400, 3: 1800, 4: 2900, 5: 2048}
    bus.sync_write(xl430.GOAL_POSITION, 4, goals)
    assert wait_for(lambda: {i: s.get(xl430.GOAL_POSITION, 4)
                             for i, s in emulator.servos.items()} == goals)
    time.sleep(0.5)  # first-order motion towards the goals
    moved = bus.sync_read(xl430.PRESENT_POSITION, 4, IDS)
    for i, goal in goals.items():
        assert abs(int.from_bytes(moved[i], "little") - goal) <= 3


def _write_extended_goal(bus, handler, value):
    bus.ph = handler
    bus.sync_write(xl430.GOAL_POSITION, 4, {3: value})


def test_sync_write_of_a_value_that_needs_stuffing(bus, emulator):
    """-131073 is FF FF FD FF on the wire: dynamixel-sdk 4.1.0 alone sends it unstuffed and the
    servo drops the packet; the driver's handler stuffs it and the servo takes it."""
    bus.write(3, xl430.OPERATING_MODE, 1, xl430.MODE_EXTENDED_POSITION)  # torque is off
    sent = []
    real_write = bus.port.writePort
    bus.port.writePort = lambda packet: sent.append(bytes(packet)) or real_write(packet)
    plain = p2.Protocol2PacketHandler()
    _write_extended_goal(bus, plain, -131073)
    assert wait_for(lambda: emulator.parser.framing_errors == 1)
    assert emulator.servos[3].get(xl430.GOAL_POSITION, 4, signed=True) != -131073
    assert b"\xff\xff\xfd\xff" in sent[-1]  # what the SDK put on the wire
    _write_extended_goal(bus, StuffingPacketHandler(), -131073)
    assert b"\xff\xff\xfd\xfd\xff" in sent[-1]
    assert wait_for(lambda: emulator.servos[3].get(xl430.GOAL_POSITION, 4, signed=True)
                    == -131073)
    assert xl430.signed(bus.read(3, xl430.GOAL_POSITION, 4), 4) == -131073


def test_corrupted_status_checksums_are_retried_then_reported(bus, emulator):
    emulator.corrupt(1)
    assert bus.read(1, xl430.ID, 1) == 1  # the retry gets a good packet
    assert bus.stats["retries"] >= 1  # one for the bad checksum (a late reply under load adds one)
    emulator.corrupt(10)
    # Under load a try can also time out before the emulator answers; the message names every
    # distinct failure of the three tries, so the corrupted replies are named either way
    with pytest.raises(DynamixelError, match="Incorrect status packet") as err:
        bus.read(1, xl430.ID, 1)
    assert err.value.servo_id == 1 and "after 3 tries" in str(err.value)


def test_the_final_error_tallies_each_distinct_failure():
    assert _tally(["A", "B", "A"]) == "A (x2); B"
    assert _tally(["A"]) == "A"


def test_the_servo_answers_a_corrupted_instruction_with_a_crc_error(bus, emulator):
    raw = bytearray(dxl.read_packet(2, xl430.ID, 1))
    raw[-1] ^= 0x5A
    bus.port.clearPort()
    bus.port.writePort(bytes(raw))
    parser, deadline, packets = dxl.PacketParser(), time.monotonic() + 1.0, []
    while not packets and time.monotonic() < deadline:
        packets = parser.feed(bus.port.readPort(64))
    assert packets and packets[0].servo_id == 2 and packets[0].error == dxl.ERR_CRC


def test_a_missing_servo_is_named(bus, emulator):
    emulator.drop(3)
    assert bus.missing(IDS) == [3]
    with pytest.raises(DynamixelError, match=r"servo\(s\) \[3\] do not answer.*power") as err:
        bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, IDS)
    assert err.value.servo_id == 3


def test_a_burst_of_corrupted_replies_is_named_as_corruption_not_as_missing_servos(bus,
                                                                                  emulator):
    """Every servo answers, with bad checksums: the cable and noise, not power and IDs."""
    emulator.corrupt(60)
    with pytest.raises(DynamixelError, match="damaged.*cable") as err:
        bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, IDS)
    assert err.value.corrupt and "do not answer" not in str(err.value)
    assert "power supply" not in str(err.value)
    emulator.corrupt_replies = 0
    assert set(bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, IDS)) == set(IDS)
    emulator.drop(3)  # silence is still a missing servo, with the power and ID hints
    with pytest.raises(DynamixelError, match=r"do not answer.*power.*ID") as err:
        bus.sync_read(xl430.STATE_ADDR, xl430.STATE_LENGTH, IDS)
    assert not err.value.corrupt


def test_a_closed_port_is_a_lost_link(bus, emulator):
    emulator.hang_up()
    with pytest.raises(DynamixelError, match="lost") as err:
        bus.read(1, xl430.ID, 1)
    assert err.value.link_lost
