"""Motions the driver makes by itself, without ROS: a move to a pose at a safe speed (reset,
sleep), and the recovery of demonstration actions from a taught trajectory."""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable

import numpy as np

from myoe_robot_interface.hardware.backend import JointReading, RobotBackend
from myoe_robot_interface.hardware.safety import SafetyLimiter


def move_to(backend: RobotBackend, limiter: SafetyLimiter, pose: np.ndarray, *, speed: float,
            tolerance: float, timeout: float, stop: threading.Event,
            lock: threading.RLock | None = None,
            on_reading: Callable[[JointReading], None] | None = None, clock=None,
            stopped_by: Callable[[], str] = lambda: "e-stop") -> str:
    """Step towards `pose` at `speed` rad/s (capped by each joint's limit), one control period
    at a time, through the limiter. Returns '' once every joint is within `tolerance`, else why
    not (timeout, `stop` set): then the arm is already told to hold the position just
    measured, and the answer names every joint that is off, with its distance (`stopped_by()`
    names what set `stop`). SerialFault
    propagates. `clock` (now() and sleep(s), seconds) times it; None: the monotonic clock."""
    lock = lock or threading.RLock()
    now, sleep = (time.monotonic, time.sleep) if clock is None else (clock.now, clock.sleep)
    step = np.minimum(speed, limiter.limits.max_velocity) * limiter.period_s
    deadline = now() + timeout
    while True:
        if stop.is_set():
            return f"stopped ({stopped_by()})"
        with lock:
            reading = backend.read()
            if on_reading is not None:
                on_reading(reading)
            error = pose - reading.position
            if np.abs(error).max() <= tolerance:
                return ""
            if now() > deadline:
                backend.write(reading.position)  # stop where it is, not at a stale target
                return (f"not reached within {timeout:g} s: "
                        f"{joints_off(limiter.limits.names, error, tolerance)} "
                        "(blocked, or the speed too low?)")
            target, _ = limiter.enforce(pose, reading.position, step)
            backend.write(target)
        sleep(limiter.period_s)


def joints_off(names: tuple[str, ...], error: np.ndarray, tolerance: float) -> str:
    """'shoulder is +0.500 rad away, gripper -0.210': the joints farther than `tolerance`
    from their target (`error` = target - position), the farthest first."""
    off = sorted((k for k in range(len(names)) if abs(error[k]) > tolerance),
                 key=lambda k: -abs(error[k]))
    if not off:
        return "every joint within the tolerance"
    first, *rest = off
    return ", ".join([f"{names[first]} is {error[first]:+.3f} rad away"]
                     + [f"{names[k]} {error[k]:+.3f}" for k in rest])


class RecoveredActions:
    """Teaching: the action of step t is the position observed `lookahead` ticks later (the
    target a position-controlled arm needed to follow the person's motion). `observe(step,
    position, last)` returns the (step, target) pairs that observation completes; the last
    observation completes every step still open."""

    def __init__(self, limiter: SafetyLimiter, lookahead: int = 1) -> None:
        if lookahead < 1:
            raise ValueError(f"lookahead must be at least 1, got {lookahead}")
        self.limits, self.lookahead = limiter.limits, lookahead
        self._open: collections.deque[int] = collections.deque()

    def start(self) -> None:
        self._open.clear()

    def observe(self, step: int, position: np.ndarray,
                last: bool) -> list[tuple[int, np.ndarray]]:
        self._open.append(step - 1)
        target = np.clip(position, self.limits.lower, self.limits.upper)
        done = []
        while self._open and (last or self._open[0] <= step - self.lookahead):
            done.append((self._open.popleft(), target))
        return done
