"""The shared safety layer on its own: limits as data, clamping to limits and to the step limit,
rejection of malformed and non-finite actions, the watchdog hold, motion at a safe speed, and the
actions recovered from a taught motion."""

import math
import threading

import numpy as np
import pytest

from myoe_robot_interface.hardware.backend import JointReading
from myoe_robot_interface.hardware.motion import RecoveredActions, joints_off, move_to
from myoe_robot_interface.hardware.safety import (
    ActionGate,
    JointLimits,
    SafetyLimiter,
    UnsafeActionError,
    Watchdog,
)

LIMITS = JointLimits(names=("a", "b", "c"), lower=np.array([-1.0, -2.0, 0.0]),
                     upper=np.array([1.0, 2.0, 0.5]), max_velocity=np.array([1.0, 2.0, math.inf]))
PERIOD = 0.1  # max step: 0.1, 0.2, unlimited


def test_limits_refuse_bad_data():
    with pytest.raises(ValueError, match="lower limit must be below"):
        JointLimits(("a",), np.array([1.0]), np.array([0.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="2 values for 1 joints"):
        JointLimits(("a",), np.array([0.0, 1.0]), np.array([1.0]), np.array([1.0]))
    with pytest.raises(ValueError, match="max_velocity must be positive"):
        JointLimits(("a",), np.array([0.0]), np.array([1.0]), np.array([0.0]))
    with pytest.raises(ValueError, match="repeat"):
        JointLimits(("a", "a"), np.zeros(2), np.ones(2), np.ones(2))
    with pytest.raises(ValueError, match="lacks the key 'upper'"):
        JointLimits.from_config([{"name": "a", "lower": 0.0}])


def test_limits_from_config_default_to_no_speed_limit():
    limits = JointLimits.from_config([{"name": "a", "lower": -1, "upper": 1},
                                      {"name": "b", "lower": -1, "upper": 1, "max_velocity": 2}])
    assert limits.has_velocity_limits.tolist() == [False, True]
    with pytest.raises(ValueError, match=r"b=1\.500 not in"):
        limits.require_inside([0.0, 1.5], "pose x")


@pytest.mark.parametrize("target, current, expected, position, step", [
    ([0.05, 0.1, 0.2], [0.0, 0.0, 0.0], [0.05, 0.1, 0.2], [0, 0, 0], [0, 0, 0]),  # untouched
    ([5.0, -5.0, 0.3], [0.95, -1.9, 0.3], [1.0, -2.0, 0.3], [1, 1, 0], [0, 0, 0]),  # limits
    ([0.9, 1.0, 0.5], [0.0, 0.0, 0.0], [0.1, 0.2, 0.5], [0, 0, 0], [1, 1, 0]),  # step
    ([9.0, 0.0, -3.0], [0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [1, 0, 1], [1, 0, 0]),  # both
])
def test_limiter_clamps_to_limits_and_step(target, current, expected, position, step):
    limiter = SafetyLimiter(LIMITS, PERIOD)
    out, clamp = limiter.enforce(np.array(target), np.array(current))
    np.testing.assert_allclose(out, expected)
    assert clamp.position.astype(int).tolist() == position
    assert clamp.step.astype(int).tolist() == step
    assert LIMITS.contains(out)


def test_a_joint_outside_its_limits_comes_back_at_the_step_limit():
    limiter = SafetyLimiter(LIMITS, PERIOD)
    out, _ = limiter.enforce(np.array([1.5, 0.0, 0.0]), np.array([1.5, 0.0, 0.0]))
    assert out[0] == pytest.approx(1.4)  # towards the range, not a jump to the limit


def test_speed_scale_shrinks_the_step():
    out, _ = SafetyLimiter(LIMITS, PERIOD, speed_scale=0.5).enforce(
        np.array([1.0, 1.0, 0.0]), np.zeros(3))
    np.testing.assert_allclose(out, [0.05, 0.1, 0.0])


@pytest.mark.parametrize("bad, match", [
    ([math.nan, 0.0, 0.0], r"not finite for joints \['a'\]"),
    ([0.0, math.inf, -math.inf], r"not finite for joints \['b', 'c'\]"),
    ([0.0, 0.0], "2 values, the arm has 3 joints"),
])
def test_malformed_actions_are_rejected(bad, match):
    with pytest.raises(UnsafeActionError, match=match):
        SafetyLimiter(LIMITS, PERIOD).enforce(np.array(bad), np.zeros(3))


def test_gate_rejects_nan_and_keeps_the_last_good_action():
    gate = ActionGate(SafetyLimiter(LIMITS, PERIOD), watchdog_timeout_s=0.5)
    gate.start(0.0, np.zeros(3))
    gate.accept([0.05, 0.05, 0.05], now=0.0)
    with pytest.raises(UnsafeActionError):
        gate.accept([math.nan, 0.0, 0.0], now=0.05)
    np.testing.assert_allclose(gate.command(np.zeros(3), now=0.1), [0.05, 0.05, 0.05])
    assert gate.counts["rejected"] == 1 and gate.counts["accepted"] == 1


def test_gate_holds_before_the_first_action():
    gate = ActionGate(SafetyLimiter(LIMITS, PERIOD))
    gate.start(0.0, np.array([0.2, 0.3, 0.1]))
    np.testing.assert_allclose(gate.command(np.array([0.25, 0.3, 0.1]), 0.1), [0.2, 0.3, 0.1])
    assert gate.holding


@pytest.mark.parametrize("timeout", [0.25, 0.5, 1.0])
def test_stale_actions_hold_within_timeout_plus_one_period(timeout):
    gate = ActionGate(SafetyLimiter(LIMITS, PERIOD), watchdog_timeout_s=timeout)
    gate.start(0.0, np.zeros(3))
    gate.accept([1.0, 1.0, 0.5], now=0.0)  # far away: the arm keeps moving while it is fresh
    position, tick, held_at = np.zeros(3), 0, None
    while held_at is None and tick < 100:
        tick += 1
        now = tick * PERIOD
        target = gate.command(position, now)
        if gate.holding:
            held_at = now
            np.testing.assert_allclose(target, position)  # holds where it is
        position = target
    assert held_at is not None and timeout < held_at <= timeout + PERIOD + 1e-9
    assert gate.counts["watchdog_holds"] == 1
    held = position.copy()
    later = gate.command(held + 0.01, held_at + 1.0)  # still the latched hold position
    np.testing.assert_allclose(later, held)
    gate.accept([0.0, 0.0, 0.0], now=held_at + 1.0)  # a fresh action resumes control
    gate.command(held, held_at + 1.05)
    assert not gate.holding


def test_watchdog_needs_a_positive_timeout_and_expires():
    with pytest.raises(ValueError):
        Watchdog(0.0)
    dog = Watchdog(0.5)
    assert dog.expired(0.0)  # never fed
    dog.feed(1.0)
    assert not dog.expired(1.5) and dog.expired(1.51)


class FakeArm:
    """A backend whose joints go exactly where they are sent (or stay, when `stuck`)."""

    def __init__(self, position, stuck=False):
        self.position, self.stuck, self.sent = np.array(position, float), stuck, []

    def read(self):
        return JointReading(self.position.copy(), np.zeros(3), np.zeros(3))

    def write(self, target):
        self.sent.append(np.array(target))
        if not self.stuck:
            self.position = np.array(target)


def test_move_to_goes_at_the_safe_speed_and_arrives():
    arm, limiter = FakeArm([0.0, 0.0, 0.0]), SafetyLimiter(LIMITS, 0.01)
    pose = np.array([0.05, -0.1, 0.4])
    error = move_to(arm, limiter, pose, speed=0.5, tolerance=1e-6, timeout=5.0,
                    stop=threading.Event())
    assert error == ""
    steps = np.abs(np.diff(np.array([np.zeros(3)] + arm.sent), axis=0))
    assert steps.max() <= 0.5 * 0.01 + 1e-12  # never faster than the asked speed
    np.testing.assert_allclose(arm.position, pose)


def test_joints_off_names_every_joint_off_farthest_first():
    names = ("a", "b", "c")
    assert joints_off(names, np.array([0.2, -0.5, 0.001]), 0.01) == \
        "b is -0.500 rad away, a +0.200"
    assert joints_off(names, np.zeros(3), 0.01) == "every joint within the tolerance"


def test_move_to_reports_a_blocked_joint_and_obeys_stop():
    arm, limiter = FakeArm([0.0, 0.0, 0.0], stuck=True), SafetyLimiter(LIMITS, 0.01)
    error = move_to(arm, limiter, np.array([0.0, 0.5, 0.0]), speed=1.0, tolerance=0.01,
                    timeout=0.05, stop=threading.Event())
    assert "b is +0.500 rad away" in error
    np.testing.assert_array_equal(arm.sent[-1], arm.position)  # told to hold where it is
    stop = threading.Event()
    stop.set()
    assert "stopped" in move_to(arm, limiter, np.zeros(3) + 0.1, speed=1.0, tolerance=0.01,
                                timeout=1.0, stop=stop)


@pytest.mark.parametrize("lookahead", [1, 2, 3])
def test_recovered_actions_are_positions_observed_later(lookahead):
    recovered = RecoveredActions(SafetyLimiter(LIMITS, PERIOD), lookahead)
    positions = [np.array([0.1 * t, 0.0, 9.0]) for t in range(6)]  # joint c beyond its limit
    actions = {}
    for t in range(1, 6):
        for step, target in recovered.observe(t, positions[t], last=t == 5):
            actions[step] = target
    assert sorted(actions) == [0, 1, 2, 3, 4]
    for step, target in actions.items():
        np.testing.assert_allclose(target[:2], positions[min(step + lookahead, 5)][:2])
        assert target[2] == 0.5  # clipped into the limits: a label the robot can take
