"""Which rclpy executor a node of the robot loop (sim bridge, actor) spins on.

  MYOE_EXECUTOR=single   rclpy's SingleThreadedExecutor (Python: waits on a wait set it
                         rebuilds on every spin)
  MYOE_EXECUTOR=events   rclpy.experimental.EventsExecutor (C++: callbacks queued by the RMW's
                         events; one thread as well)

Both run every callback on one thread, which the actor needs (see nodes/actor.py), and both
run the loop to the end and stop on SIGINT now that the spin goes in slices (spin.py; before,
the EventsExecutor ran no callback at all). Measured through the graph (bench_graph, 2 cores
under load ~3, 4 paired runs, 2026-12-21): events gave 1.15x the env steps/s of single at N=1
and 1.10x at N=4. DEFAULT stays single all the same: under the EventsExecutor an exception
raised in a service client's done callback (the actor's setup, which rejects a bad
config_overrides with a ValueError) ended the process in a segmentation fault instead of the
node's one-line error and exit status 1 (run_node.py). MYOE_EXECUTOR=events is there for whoever
wants the 10-15%.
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
