"""The 7Bot V2 protocol byte for byte, and the 7Bot backend against the emulated controller on a
pseudo-terminal: read, write and feedback frames, corrupted checksums, forceless mode."""

import time

import numpy as np
import pytest

from myoe_7bot_driver import sevenbot_protocol as proto
from myoe_7bot_driver.emulator import SevenBotEmulator
from myoe_7bot_driver.sevenbot_arm import SevenBotArm
from myoe_robot_interface.hardware.backend import SerialFault
from myoe_robot_interface.hardware.robot_config import default_config_path, load_robot_config

CONFIG = load_robot_config(default_config_path("myoe_7bot_driver", "sevenbot.yaml"))


def crc_as_the_maker_writes_it(data: bytes) -> int:
    """CRC16/MODBUS the long way (bit-reversed input and output, polynomial 0x8005), as the
    Arm7Bot library computes it: an independent check of the table-free version."""
    def reverse(value: int, bits: int) -> int:
        return int(f"{value:0{bits}b}"[::-1], 2)

    crc = 0xFFFF
    for byte in data:
        crc ^= reverse(byte, 8) << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return reverse(crc, 16)


def wait_for(condition, timeout=1.0):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.005)
    return condition()


def test_crc_matches_the_standard_check_value_and_the_makers_algorithm():
    assert proto.crc16_modbus(b"123456789") == 0x4B37  # CRC-16/MODBUS check value
    for data in (b"\xaa\x77\x03\x53\x07", b"\xaa\x77\x04\x2e\x07" + bytes(range(80, 87))):
        assert proto.crc16_modbus(data) == crc_as_the_maker_writes_it(data)


def test_frames_byte_for_byte():
    crc = crc_as_the_maker_writes_it(bytes.fromhex("AA 77 03 53 07"))
    assert proto.read_request(83, 7) == bytes.fromhex("AA 77 03 53 07") + bytes(
        [crc & 0xFF, crc >> 8])
    write = proto.write_request(proto.MOTOR_STATUS, bytes([2]))
    assert write[:6] == bytes.fromhex("AA 77 04 1D 01 02") and len(write) == 8
    with pytest.raises(ValueError):
        proto.write_request(46, b"")


def test_parser_splits_replies_and_feedback_and_rejects_bad_crcs():
    reply = proto.frame(proto.READ, 0, bytes([7, 20]))
    feedback = proto.frame(proto.FEEDBACK, proto.ANGLE_FEEDBACK, bytes(range(90, 97)))
    bad = bytearray(feedback)
    bad[7] ^= 0x10  # one angle flipped in transit
    parser = proto.FrameParser(requests=False)
    frames = parser.feed(b"\x13\x00" + reply + bytes(bad) + feedback[:4])
    frames += parser.feed(feedback[4:])
    assert [(f.kind, f.addr, f.data) for f in frames] == [
        (proto.READ, 0, bytes([7, 20])), (proto.FEEDBACK, 83, bytes(range(90, 97)))]
    assert parser.crc_errors == 1
    (request,) = proto.FrameParser(requests=True).feed(proto.read_request(83, 7))
    assert (request.kind, request.addr, request.count, request.data) == (3, 83, 7, b"")


@pytest.fixture
def emulator():
    emu = SevenBotEmulator([90, 100, 80, 90, 90, 90, 90])
    yield emu
    emu.close()


@pytest.fixture
def arm(emulator):
    arm = SevenBotArm(CONFIG, emulator.port, retries=2)
    arm.connect()
    yield arm
    arm.close()


def test_connect_reads_the_controller_and_starts_feedback(arm, emulator):
    assert arm.firmware["device_type"] == "7" and arm.firmware["version"] == "2.0"
    assert arm.firmware["firmware_offsets_deg"] == "0,0,0,0,0,0,0"
    assert emulator.status == proto.STATUS_SERVO
    assert emulator.registers[proto.ANGLE_FEEDBACK_RATE] == 50
    speeds = list(emulator.registers[proto.SPEEDS:proto.SPEEDS + 7])
    assert speeds[0] == int(np.ceil(np.degrees(1.0) / 1.9))  # max_velocity 1.0 rad/s
    frames = emulator.frames_sent
    time.sleep(0.5)
    assert 10 <= emulator.frames_sent - frames <= 30  # about 25 at 50 per second
    np.testing.assert_allclose(arm.read().position[:3], np.radians([0, 10, -10]), atol=1e-9)


def test_write_moves_the_servos_in_whole_degrees(arm, emulator):
    target = np.radians([20.0, 10.0, 5.0, -10.0, 0.0, 30.0, 0.0])
    arm.write(target)
    assert wait_for(lambda: emulator.targets().tolist() == [110, 100, 95, 80, 90, 120, 90])
    assert wait_for(lambda: np.allclose(arm.read().position, target, atol=np.radians(1)), 3)


def test_forceless_mode_lets_a_hand_move_the_arm(arm, emulator):
    arm.set_torque(False)
    assert emulator.status == proto.STATUS_FORCELESS
    emulator.hand = np.array([60, 100, 80, 90, 90, 90, 90], float)
    assert wait_for(lambda: abs(arm.read().position[0] - np.radians(-30)) < 1e-6)
    arm.set_torque(True)  # servo mode again, holding where the hand left it
    assert emulator.targets()[0] == 60 and emulator.status == proto.STATUS_SERVO


def test_corrupted_feedback_frames_are_rejected(arm, emulator):
    errors = arm.stats["crc_errors"]
    emulator.corrupt(5)
    assert wait_for(lambda: arm.stats["crc_errors"] >= errors + 5)
    assert arm.read().position.shape == (7,)  # good frames follow


def test_the_controller_ignores_a_frame_with_a_bad_crc(arm, emulator):
    raw = bytearray(proto.write_request(proto.ANGLES, bytes([10] * 7)))
    raw[-1] ^= 0xFF
    arm._serial.write(bytes(raw))
    assert wait_for(lambda: emulator.parser.crc_errors == 1)
    assert emulator.targets()[0] != 10


def test_damaged_replies_are_named_as_corruption_and_silence_as_silence(arm, emulator):
    emulator.corrupt(10_000)  # every frame from now on: feedback and replies
    with pytest.raises(SerialFault, match=r"damaged frame\(s\) meanwhile.*USB cable"):
        arm.read_registers(proto.MOTOR_STATUS, 1)
    emulator.corrupt_frames = 0
    emulator.silent = True
    with pytest.raises(SerialFault, match="the arm is silent.*power supply"):
        arm.read_registers(proto.MOTOR_STATUS, 1)
    emulator.silent = False


def test_an_arm_that_does_not_answer_is_reported_with_causes(emulator):
    emulator.silent = True
    arm = SevenBotArm(CONFIG, emulator.port, retries=1, reply_timeout_s=0.05)
    with pytest.raises(SerialFault, match="does not answer.*power.*V2 firmware"):
        arm.connect()
    arm.close()


def test_a_closed_port_is_a_lost_link(arm, emulator):
    emulator.hang_up()
    time.sleep(0.1)
    with pytest.raises(SerialFault, match="lost") as err:
        arm.read()
        arm.write(np.zeros(7))
    assert err.value.link_lost
