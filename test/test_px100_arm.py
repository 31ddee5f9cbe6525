"""The PincherX-100 backend against the emulated bus: start-up checks, modes and profiles, the
gripper in both modes at the shipped control rates (on the emulator's simulated clock), torque,
hardware errors from the cyclic read, and reboot."""

import time

import numpy as np
import pytest

from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import DynamixelError
from myoe_px100_driver.emulator import DynamixelBusEmulator, SimulatedClock
from myoe_px100_driver.px100_arm import Px100Arm, gripper_pwm
from myoe_robot_interface.hardware.robot_config import default_config_path, load_robot_config
from myoe_robot_interface.hardware.safety import SafetyLimiter

CONFIG = load_robot_config(default_config_path("myoe_px100_driver", "px100.yaml"))
IDS = [j["id"] for j in CONFIG["joints"]]
# The emulator is a thread of this process: on a loaded CI machine it can miss the SDK's
# 34 ms reply window, which the tests here are not about
LATENCY_MS = 50.0


@pytest.fixture
def emulator():
    emu = DynamixelBusEmulator({i: 0.1 * k for k, i in enumerate(IDS)})
    yield emu
    emu.close()


@pytest.fixture
def arm(emulator):
    arm = Px100Arm(CONFIG, emulator.port, 1_000_000, retries=1, latency_ms=LATENCY_MS)
    arm.connect()
    yield arm
    arm.close()


def test_start_up_names_the_missing_servos_and_the_usual_causes(emulator):
    emulator.drop(3)
    emulator.drop(5)
    # one retry, as the arm fixture: with none, a reply of a present servo (wrist_angle) that
    # came late while the machine was busy counted it as missing too (seen once in CI)
    arm = Px100Arm(CONFIG, emulator.port, 1_000_000, retries=1, latency_ms=LATENCY_MS)
    with pytest.raises(DynamixelError) as err:
        arm.connect()
    text = str(err.value)
    assert "elbow (ID 3), gripper (ID 5)" in text and "waist" not in text
    assert "power" in text and "baud" in text and "U2D2" in text
    assert err.value.servo_id == 3
    arm.close()


def test_connect_sets_modes_profiles_and_torque(arm, emulator):
    servos = emulator.servos
    assert CONFIG["gripper"]["mode"] == "position"  # the shipped mode: the servo's own loop
    assert [servos[i].mode for i in IDS] == [xl430.MODE_POSITION] * 5
    assert servos[5].get(xl430.PWM_LIMIT, 2) == CONFIG["gripper"]["pwm_limit"]  # grip strength
    assert servos[4].get(xl430.PWM_LIMIT, 2) == xl430.PWM_MAX
    assert all(servos[i].torque for i in IDS)
    expected = round(1.5 / xl430.VELOCITY_UNIT)  # min(profile 2.0, waist max_velocity 1.5)
    assert servos[1].get(xl430.PROFILE_VELOCITY, 4) == expected
    reading = arm.read()
    np.testing.assert_allclose(reading.position, [0.0, 0.1, 0.2, 0.3, 0.4], atol=2e-3)
    assert arm.models == {i: xl430.MODEL_NUMBER for i in IDS}


@pytest.mark.parametrize("mode", ["position", "pwm"])
def test_targets_move_the_arm_and_the_gripper(emulator, mode):
    arm = Px100Arm(with_gripper_mode(mode), emulator.port, 1_000_000, retries=1,
                   latency_ms=LATENCY_MS, control_period_s=0.02)
    arm.connect()
    target = np.array([0.3, -0.2, 0.5, 0.6, -0.3])
    for _ in range(60):
        arm.write(target)
        time.sleep(0.02)
        reading = arm.read()  # in pwm mode the gripper's PWM follows its position error
    arm.close()
    np.testing.assert_allclose(reading.position, target, atol=0.03)


def with_gripper_mode(mode: str) -> dict:
    return dict(CONFIG, gripper=dict(CONFIG["gripper"], mode=mode))


def test_the_pwm_gain_is_scaled_by_the_control_period():
    assert gripper_pwm(0.1, 0.1, 600.0, 350) == 60  # 10 Hz: the configured gain
    # 1 Hz: half the error in one period at the no-load speed, 0.5 * 885 / 5.97 = 74 PWM/rad
    assert gripper_pwm(0.1, 1.0, 600.0, 350) == 7
    assert gripper_pwm(-2.0, 0.1, 600.0, 350) == -350  # saturates at the grip strength
    assert gripper_pwm(0.005, 1.0, 600.0, 350) == 0  # the deadband


class SteppedArm:
    """The driver's control loop, one tick at a time on the emulator's simulated clock: read,
    the target through the safety layer's step limit, write, then exactly one control period
    of motion (a ping first, so the emulator has taken the write before the clock moves)."""

    def __init__(self, mode: str, rate: float, start: dict[int, float]) -> None:
        self.clock, self.period = SimulatedClock(), 1.0 / rate
        stops = {i: (lo - 0.05, hi + 0.05)  # as the driver's emulator: just past the limits
                 for i, lo, hi in zip(IDS, CONFIG["limits"].lower, CONFIG["limits"].upper)}
        self.emulator = DynamixelBusEmulator(start, stops=stops, clock=self.clock)
        self.arm = Px100Arm(with_gripper_mode(mode), self.emulator.port, 1_000_000, retries=2,
                            latency_ms=LATENCY_MS, control_period_s=self.period)
        self.arm.connect()
        self.limiter = SafetyLimiter(CONFIG["limits"], self.period)

    def tick(self, target: np.ndarray | None = None) -> np.ndarray:
        """One control period towards `target` (None: hold the measured position); the
        position measured at its start."""
        position = self.arm.read().position
        goal, _ = self.limiter.enforce(position if target is None else target, position)
        self.arm.write(goal)
        self.arm.bus.ping(IDS[0])
        self.clock.advance(self.period)
        return position

    def close(self) -> None:
        self.arm.close()
        self.emulator.close()


@pytest.mark.parametrize("mode", ["position", "pwm"])
@pytest.mark.parametrize("rate", [1.0, 10.0])  # the block picking rate, and the default
def test_the_gripper_settles_and_holds_a_target_for_30_s(mode, rate):
    """Simulated time: 30 s of control at 1 Hz is 30 ticks, however slow the machine."""
    stepped = SteppedArm(mode, rate, {i: 0.0 for i in IDS})
    lower, upper = CONFIG["limits"].lower[-1], CONFIG["limits"].upper[-1]
    try:
        held = np.array([0.0, 0.0, 0.0, 0.0, 0.5])
        settle = [stepped.tick(held)[-1] for _ in range(int(5 * rate))]  # 5 s to get there
        hold = [stepped.tick(held)[-1] for _ in range(int(30 * rate))]
        idle = [stepped.tick()[-1] for _ in range(int(30 * rate))]  # the watchdog's hold
    finally:
        stepped.close()
    assert lower <= min(settle + hold + idle) and max(settle + hold + idle) <= upper
    assert np.abs(np.array(hold) - 0.5).max() <= 0.05, (min(hold), max(hold))
    assert np.abs(np.array(idle) - idle[0]).max() <= 0.05, (min(idle), max(idle))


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
    before = arm.bus.stats["transactions"]
    for _ in range(5):
        arm.read()
    assert arm.bus.stats["transactions"] == before + 5  # healthy: the sync read alone
    with emulator.lock:
        emulator.servos[3].fail(5)  # overload: the servo drops its torque
    arm.read()  # its status in the sync read carries the alert bit: the cause is read once
    level, message = arm.health()
    assert level == "error" and "elbow (ID 3): overload" in message
    assert arm.servo_faults() == {3: "elbow (ID 3): overload"}
    before = arm.bus.stats["transactions"]
    arm.read()
    assert arm.bus.stats["transactions"] == before + 1  # known: not read again
    arm.reboot(3)
    assert arm.health() == ("ok", "") and arm.servo_faults() == {}
    assert emulator.servos[3].torque and emulator.servos[3].mode == xl430.MODE_POSITION
    with pytest.raises(ValueError, match="not one of this arm's"):
        arm.reboot(9)


def test_a_rebooted_pwm_gripper_gets_goal_pwm_0_before_its_torque(emulator):
    arm = Px100Arm(with_gripper_mode("pwm"), emulator.port, 1_000_000, retries=1,
                   latency_ms=LATENCY_MS)
    arm.connect()
    try:
        gripper = emulator.servos[5]
        assert gripper.mode == xl430.MODE_PWM and gripper.get(xl430.GOAL_PWM, 2) == 0
        with emulator.lock:
            gripper.fail(5)
        arm.reboot(5)  # the servo comes back with Goal PWM = its PWM Limit
        start = arm.read().position[-1]
        time.sleep(0.3)
        assert gripper.torque and gripper.get(xl430.GOAL_PWM, 2, signed=True) == 0
        assert arm.read().position[-1] == pytest.approx(start, abs=0.01)  # it does not run off
    finally:
        arm.close()


def test_a_servo_lost_mid_run_is_named_with_its_joint_and_the_causes(arm, emulator):
    """The others read on; the lost one is NaN, named with the causes, until re-armed."""
    arm.read()
    emulator.drop(3)
    reading = arm.read()
    assert reading.lost == (2,) and reading.back == ()
    assert np.isnan(reading.position[2]) and np.isfinite(np.delete(reading.position, 2)).all()
    level, message = arm.health()
    assert level == "error" and "do not answer: elbow (ID 3)" in message and "power" in message
    assert arm.rearm() == [] and arm.lost == {3}, "silent still: nothing re-armed"
    emulator.plug(3)
    time.sleep(0.6)  # the lost servo is pinged at most every 0.5 s
    assert arm.read().back == (2,)
    assert arm.rearm() == [2] and arm.read().lost == ()
    assert emulator.servos[3].torque
