"""Motions the driver makes by itself, without ROS: a move to a pose at a safe speed (reset,
sleep), and the recovery of demonstration actions from a taught trajectory."""

from __future__ import annotations

import collections
import threading
import time
from collections.abc import Callable

import numpy as np

from myoe_agent.hardware.backend import JointReading, RobotBackend
from myoe_agent.hardware.safety import SafetyLimiter


def move_to(backend: RobotBackend, limiter: SafetyLimiter, pose: np.ndarray, *, speed: float,
            tolerance: float, timeout: float, stop: threading.Event,
            lock: threading.RLock | None = None,
            on_reading: Callable[[JointReading], None] | None = None) -> str:
    """Step towards `pose` at `speed` rad/s (capped by each joint's limit), one control period
    at a time, through the limiter. Returns '' once every joint is within `tolerance`, else why
    not (timeout, `stop` set). SerialFault propagates."""
    lock = lock or threading.RLock()
    step = np.minimum(speed, limiter.limits.max_velocity) * limiter.period_s
    deadline = time.monotonic() + timeout
    while True:
        if stop.is_set():
            return "stopped (e-stop)"
        with lock:
            reading = backend.read()
            if on_reading is not None:
                on_reading(reading)
            error = pose - reading.position
            if np.abs(error).max() <= tolerance:
                return ""
            if time.monotonic() > deadline:
                worst = int(np.abs(error).argmax())
                return (f"not reached within {timeout:g} s: {limiter.limits.names[worst]} is "
                        f"{error[worst]:+.3f} rad away (blocked, or the speed too low?)")
            target, _ = limiter.enforce(pose, reading.position, step)
            backend.write(target)
        time.sleep(limiter.period_s)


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
