"""Which rclpy executor a node of the robot loop (sim bridge, actor) spins on.

  MYOE_EXECUTOR=single   rclpy's SingleThreadedExecutor (Python: waits on a wait set it
                         rebuilds on every spin)
  MYOE_EXECUTOR=events   rclpy.experimental.EventsExecutor (C++: callbacks queued by the RMW's
                         events; one thread as well)

Both run every callback on one thread, which the actor needs (see nodes/actor.py). DEFAULT is
the one bench_graph measured faster through the graph without a hang (docs/bench.txt); the
variable is there to measure the other.
"""

from __future__ import annotations

import os
from collections.abc import Callable

from rclpy.executors import Executor, SingleThreadedExecutor

ENV = "MYOE_EXECUTOR"
CHOICES = ("single", "events")
DEFAULT = "single"


def executor_factory(default: str = DEFAULT) -> Callable[[], Executor]:
    """The executor class (or factory) MYOE_EXECUTOR names, else `default`; a ValueError
    names the choices."""
    choice = os.environ.get(ENV, "") or default
    if choice not in CHOICES:
        raise ValueError(f"{ENV} must be one of {CHOICES}, got {choice!r}")
    if choice == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor
    return SingleThreadedExecutor
