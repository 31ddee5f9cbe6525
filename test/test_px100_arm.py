"""The PincherX-100 backend against the emulated bus: start-up checks, modes and profiles, the
PWM gripper, torque, hardware errors and reboot."""

import time

import numpy as np
import pytest

from myoe_agent.hardware.robot_config import default_config_path, load_robot_config
from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import DynamixelError
from myoe_px100_driver.emulator import DynamixelBusEmulator
from myoe_px100_driver.px100_arm import Px100Arm

CONFIG = load_robot_config(default_config_path("myoe_px100_driver", "px100.yaml"))
IDS = [j["id"] for j in CONFIG["joints"]]


@pytest.fixture
def emulator():
    emu = DynamixelBusEmulator({i: 0.1 * k for k, i in enumerate(IDS)})
    yield emu
    emu.close()


@pytest.fixture
def arm(emulator):
    arm = Px100Arm(CONFIG, emulator.port, 1_000_000, retries=1)
    arm.connect()
    yield arm
    arm.close()


def test_start_up_names_the_missing_servos_and_the_usual_causes(emulator):
    emulator.drop(3)
    emulator.drop(5)
    arm = Px100Arm(CONFIG, emulator.port, 1_000_000, retries=0)
    with pytest.raises(DynamixelError) as err:
        arm.connect()
    text = str(err.value)
    assert "elbow (ID 3), gripper (ID 5)" in text and "waist" not in text
    assert "power" in text and "baud" in text and "U2D2" in text
    assert err.value.servo_id == 3
    arm.close()


def test_connect_sets_modes_profiles_and_torque(arm, emulator):
    servos = emulator.servos
    assert [servos[i].mode for i in IDS] == [xl430.MODE_POSITION] * 4 + [xl430.MODE_PWM]
    assert all(servos[i].torque for i in IDS)
    expected = round(1.5 / xl430.VELOCITY_UNIT)  # min(profile 2.0, waist max_velocity 1.5)
    assert servos[1].get(xl430.PROFILE_VELOCITY, 4) == expected
    reading = arm.read()
    np.testing.assert_allclose(reading.position, [0.0, 0.1, 0.2, 0.3, 0.4], atol=2e-3)
    assert arm.models == {i: xl430.MODEL_NUMBER for i in IDS}


def test_targets_move_the_arm_and_the_pwm_gripper(arm):
    target = np.array([0.3, -0.2, 0.5, 0.6, -0.3])
    for _ in range(60):
        arm.write(target)
        time.sleep(0.02)
        reading = arm.read()  # the gripper's PWM follows its position error
    np.testing.assert_allclose(reading.position, target, atol=0.03)


def test_torque_off_lets_a_hand_move_the_arm(arm, emulator):
    arm.set_torque(False)
    assert not any(s.torque for s in emulator.servos.values())
    emulator.servos[2].hand = 0.8
    time.sleep(0.2)
    assert arm.read().position[1] == pytest.approx(0.8, abs=0.01)
    arm.set_torque(True)  # holds where the hand left it, no jump back
    emulator.servos[2].hand = None
    time.sleep(0.2)
    assert arm.read().position[1] == pytest.approx(0.8, abs=0.01)


def test_a_hardware_error_is_reported_and_cleared_by_a_reboot(arm, emulator):
    with emulator.lock:
        emulator.servos[3].fail(5)  # overload: the servo drops its torque
    arm._check_hardware_errors()
    level, message = arm.health()
    assert level == "error" and "elbow (ID 3): overload" in message
    arm.reboot(3)
    assert arm.health() == ("ok", "")
    assert emulator.servos[3].torque and emulator.servos[3].mode == xl430.MODE_POSITION
    with pytest.raises(ValueError, match="not one of this arm's"):
        arm.reboot(9)
