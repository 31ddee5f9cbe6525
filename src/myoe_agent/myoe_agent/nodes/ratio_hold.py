"""The actor's side of the replay's train ratio: in a lockstep simulation, wait before a reset
while the learner lags the ratio (replay/may_insert says so); a real robot is never held.

Without it the ratio floats with machine load: the replay server held only the learner, so a
slow learner (a busy machine, emulated bf16) let the actor run ahead, and one measured run made
4 replayed steps per env step against the configured 32 with a mostly untrained policy.

The wait never blocks the executor: a timer asks the replay server (which answers at once, or
as soon as the learner catches up, or after its own capped wait) until it allows the next
episode, then calls the continuation. Held time is counted (stats `held_s`, `holds`) and a hold
that lasts is logged every LOG_EVERY_S with the replay's reason.
"""

from __future__ import annotations

import time
from collections.abc import Callable

from myoe_msgs.srv import MayInsert
from rclpy.node import Node

from myoe_robot_interface.spec import RobotSpec

SETTINGS = ("auto", "true", "false")
POLL_S = 0.1  # at most one may_insert request per this period
ASK_TIMEOUT_S = 1.0  # the replay server may hold each request this long (capped on its side)
LOG_EVERY_S = 10.0


def check_setting(setting: str) -> str:
    """The hold_for_learner value, or a ValueError naming the valid ones."""
    if setting not in SETTINGS:
        raise ValueError(f"hold_for_learner must be one of {SETTINGS}, got {setting!r}")
    return setting


def holds_for_learner(setting: str, spec: RobotSpec) -> bool:
    """Whether an actor of this robot waits for the learner: auto holds a lockstep simulation
    (control_rate_hz 0) and never a robot that runs at a fixed rate."""
    if check_setting(setting) == "auto":
        return spec.control_rate_hz == 0.0
    return setting == "true"


class RatioHold:
    """Waits, without blocking, until the replay server allows another episode."""

    def __init__(self, node: Node, service: str, in_flight: Callable[[], int],
                 callback_group=None) -> None:
        self.node, self.in_flight = node, in_flight
        self.client = node.create_client(MayInsert, service, callback_group=callback_group)
        self.timer = node.create_timer(POLL_S, self._poll, callback_group=callback_group)
        self.timer.cancel()
        self.counts = {"held_s": 0.0, "holds": 0}
        self._then: list[Callable[[], None]] = []  # what waits for the next allowance
        self._future = None
        self._since = self._last_log = 0.0
        self._refused = False

    @property
    def waiting(self) -> bool:
        return bool(self._then)

    def wait_then(self, then: Callable[[], None]) -> None:
        """Call `then` once the replay server allows the next episode (at once, usually). What
        asks while a wait is on (another group of a robot that steps in groups) goes with it."""
        self._then.append(then)
        if len(self._then) > 1:
            return
        self._refused = False
        self._since = self._last_log = time.monotonic()
        self.timer.reset()
        self._poll()

    def _poll(self) -> None:
        if not self._then:  # released: the timer stops itself (see _answered)
            self.timer.cancel()
            return
        if self._future is not None:
            return
        if self.in_flight() > 0:  # the last episode must be counted before we ask
            return
        if not self.client.service_is_ready():
            self._note("the replay server's may_insert service is not available")
            return
        self._future = self.client.call_async(MayInsert.Request(timeout_s=ASK_TIMEOUT_S))
        self._future.add_done_callback(self._answered)

    def _answered(self, future) -> None:
        self._future = None
        answer = future.result()
        if answer is None or not answer.allowed:
            self._refused = True
            self._note(answer.message if answer is not None else "no answer from may_insert")
            return
        held = time.monotonic() - self._since
        if self._refused:
            self.counts["holds"] += 1
            self.counts["held_s"] += held
            if held >= LOG_EVERY_S:
                self.node.get_logger().info(f"rate limiter released the actor after "
                                            f"{held:.0f} s")
        # the timer is not cancelled here: cancelled from another callback while a
        # multi-threaded executor holds it ready, its take fails ("timer is canceled"); its
        # next tick, with nothing waiting, cancels it
        waiting, self._then = self._then, []
        for then in waiting:
            then()

    def _note(self, reason: str) -> None:
        now = time.monotonic()
        if now - self._last_log >= LOG_EVERY_S:
            self._last_log = now
            self.node.get_logger().info(f"held by the rate limiter for "
                                        f"{now - self._since:.0f} s before the next episode: "
                                        f"{reason}")

    def stats(self) -> dict[str, float]:
        held = self.counts["held_s"] + (time.monotonic() - self._since
                                        if self._then and self._refused else 0.0)
        return {"held_s": round(held, 3), "holds": self.counts["holds"],
                "held_now": float(self.waiting and self._refused)}
