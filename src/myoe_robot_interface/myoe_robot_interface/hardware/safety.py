"""The safety layer both hardware drivers share: joint limits as data, a limiter that clamps a
target to the limits and to a maximum step per control period, rejection of malformed or
non-finite actions, and a watchdog that turns stale actions into a position hold.

Pure Python and numpy, no ROS: the driver node calls `ActionGate.accept` when an action arrives
and `ActionGate.command` once per control tick, and sends what `command` returns to the motors.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np


class UnsafeActionError(ValueError):
    """An action that must never reach a motor: wrong size, NaN or inf."""


@dataclasses.dataclass(frozen=True)
class JointLimits:
    """Position limits (radians) and an optional speed limit (rad/s) per joint.

    `max_velocity[i]` is `inf` where joint i has no speed limit (`has_velocity_limits` is False
    there); a limiter then bounds the step of that joint by its position range only.
    """

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray

    def __post_init__(self) -> None:
        n = len(self.names)
        if n == 0:
            raise ValueError("joint limits need at least one joint")
        if len(set(self.names)) != n:
            raise ValueError(f"joint names repeat: {list(self.names)}")
        for field in ("lower", "upper", "max_velocity"):
            value = np.asarray(getattr(self, field), np.float64)
            if value.shape != (n,):
                raise ValueError(f"joint limits: {field} has {value.size} values for {n} joints")
            object.__setattr__(self, field, value)
        if not (np.isfinite(self.lower).all() and np.isfinite(self.upper).all()):
            raise ValueError("joint position limits must be finite")
        bad = [name for name, lo, hi in zip(self.names, self.lower, self.upper) if lo >= hi]
        if bad:
            raise ValueError(f"joints {bad}: lower limit must be below upper limit")
        if (np.isnan(self.max_velocity) | (self.max_velocity <= 0)).any():
            raise ValueError("max_velocity must be positive (inf: no speed limit)")

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def has_velocity_limits(self) -> np.ndarray:
        return np.isfinite(self.max_velocity)

    def contains(self, position: np.ndarray, margin: float = 0.0) -> bool:
        position = np.asarray(position, np.float64)
        return bool(((position >= self.lower - margin) & (position <= self.upper + margin)).all())

    def require_inside(self, position: Sequence[float], what: str) -> np.ndarray:
        """`position` as an array, or ValueError naming the joints outside the limits."""
        position = np.asarray(position, np.float64)
        if position.shape != (self.size,):
            raise ValueError(f"{what} has {position.size} values for {self.size} joints")
        outside = [f"{n}={p:.3f} not in [{lo:.3f}, {hi:.3f}]" for n, p, lo, hi in
                   zip(self.names, position, self.lower, self.upper) if not lo <= p <= hi]
        if outside:
            raise ValueError(f"{what} is outside the joint limits: {'; '.join(outside)}")
        return position

    @classmethod
    def from_config(cls, joints: Sequence[Mapping[str, Any]]) -> JointLimits:
        """From a robot YAML's `joints` list: entries with name, lower, upper and optionally
        max_velocity (rad/s; absent: no speed limit)."""
        try:
            return cls(names=tuple(str(j["name"]) for j in joints),
                       lower=np.array([float(j["lower"]) for j in joints]),
                       upper=np.array([float(j["upper"]) for j in joints]),
                       max_velocity=np.array([float(j.get("max_velocity", math.inf))
                                              for j in joints]))
        except KeyError as err:
            raise ValueError(f"a joint entry lacks the key {err}") from None


@dataclasses.dataclass
class Clamp:
    """What the limiter changed in one target: per-joint flags."""

    position: np.ndarray  # clipped to [lower, upper]
    step: np.ndarray      # clipped to the maximum step around the current position

    @property
    def any(self) -> bool:
        return bool(self.position.any() or self.step.any())


class SafetyLimiter:
    """Clamps joint targets to the limits and to `max_velocity * period` around the measured
    position, so a target far away is approached at the speed limit, one period at a time."""

    def __init__(self, limits: JointLimits, period_s: float, speed_scale: float = 1.0) -> None:
        if not period_s > 0:
            raise ValueError(f"the control period must be positive, got {period_s}")
        if not 0 < speed_scale <= 1:
            raise ValueError(f"speed_scale must be in (0, 1], got {speed_scale}")
        self.limits = limits
        self.period_s = float(period_s)
        self.max_step = limits.max_velocity * speed_scale * self.period_s

    def check(self, action: Sequence[float]) -> np.ndarray:
        """The action as float64, or UnsafeActionError when its size is wrong or it holds NaN
        or inf."""
        values = np.asarray(action, dtype=np.float64)
        if values.shape != (self.limits.size,):
            raise UnsafeActionError(f"action has {values.size} values, the arm has "
                                    f"{self.limits.size} joints {list(self.limits.names)}")
        if not np.isfinite(values).all():
            bad = [n for n, v in zip(self.limits.names, values) if not math.isfinite(v)]
            raise UnsafeActionError(f"action is not finite for joints {bad}: {values.tolist()}")
        return values

    def enforce(self, target: np.ndarray, current: np.ndarray,
                max_step: np.ndarray | None = None) -> tuple[np.ndarray, Clamp]:
        """Clamp `target` into the limits, then to `current +- max_step` (default: the speed
        limit times the period). A current position outside the limits moves back inside at
        the step limit instead of jumping."""
        target = self.check(target)
        current = np.asarray(current, np.float64)
        step = self.max_step if max_step is None else np.asarray(max_step, np.float64)
        inside = np.clip(target, self.limits.lower, self.limits.upper)
        stepped = np.clip(inside, current - step, current + step)
        return stepped, Clamp(position=inside != target, step=stepped != inside)


class Watchdog:
    """Expires when `feed` was not called for `timeout_s` seconds (times from a monotonic
    clock, passed in so tests control them)."""

    def __init__(self, timeout_s: float) -> None:
        if not timeout_s > 0:
            raise ValueError(f"the watchdog timeout must be positive, got {timeout_s}")
        self.timeout_s = float(timeout_s)
        self.last_feed: float | None = None

    def feed(self, now: float) -> None:
        self.last_feed = now

    def age(self, now: float) -> float:
        return math.inf if self.last_feed is None else now - self.last_feed

    def expired(self, now: float) -> bool:
        return self.age(now) > self.timeout_s


class ActionGate:
    """The one path from an incoming action to a motor command.

    `accept` validates and stores the newest action (rejections are counted and raised);
    `command` returns the target to send this tick: the newest action through the limiter, or,
    once no action arrived for the watchdog timeout, the position measured when it expired
    (held until a new action arrives). Thread-safe: actions arrive on another thread than ticks.
    """

    def __init__(self, limiter: SafetyLimiter, watchdog_timeout_s: float = 0.5) -> None:
        self.limiter = limiter
        self.watchdog = Watchdog(watchdog_timeout_s)
        self._lock = threading.Lock()
        self._action: np.ndarray | None = None
        self._hold: np.ndarray | None = None
        self.holding = True
        self.counts = {"accepted": 0, "rejected": 0, "clamped_position": 0, "clamped_step": 0,
                       "watchdog_holds": 0}

    def start(self, now: float, position: np.ndarray) -> None:
        """A new episode (or re-arm): forget old actions, hold `position` until one arrives."""
        with self._lock:
            self._action = None
            self._hold = np.asarray(position, np.float64).copy()
            self.holding = True
            self.watchdog.feed(now)

    def accept(self, action: Sequence[float], now: float) -> np.ndarray:
        try:
            values = self.limiter.check(action)
        except UnsafeActionError:
            with self._lock:
                self.counts["rejected"] += 1
            raise
        with self._lock:
            self._action = values
            self.counts["accepted"] += 1
            self.watchdog.feed(now)
        return values

    def command(self, position: np.ndarray, now: float) -> np.ndarray:
        """The target for this tick, given the measured joint positions."""
        position = np.asarray(position, np.float64)
        with self._lock:
            if self._action is not None and self.watchdog.expired(now):
                self._action, self._hold = None, position.copy()
                self.counts["watchdog_holds"] += 1
            if self._action is None:
                self.holding = True
                hold = position if self._hold is None else self._hold
                target, _ = self.limiter.enforce(hold, position)
                return target
            self.holding = False
            target, clamp = self.limiter.enforce(self._action, position)
            self.counts["clamped_position"] += int(clamp.position.any())
            self.counts["clamped_step"] += int(clamp.step.any())
            return target
