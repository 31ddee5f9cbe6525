"""Spinning a node's executor until shutdown, where a shutdown that races the executor ends it
cleanly.

SIGINT/SIGTERM shut the rcl context down from rclpy's signal handler, at any moment; an executor
that is just building its next wait set then raises RCLError ("the given context is not
valid") instead of ExternalShutdownException, and the node would exit with status 1 on a
perfectly normal Ctrl-C (seen with the drivers' MultiThreadedExecutor under load).

The spin goes in slices of SLICE_S, checking the context and the future between them, as
rclpy's Python executors do inside spin() anyway. rclpy's EventsExecutor (Jazzy, 7.1.x) needs
it: its spin() and its spin_until_future_complete() without a timeout run no callback at all
and never see a shutdown (the node never started, and ignored SIGINT), while with a timeout
it runs as it should (test/test_actor_executor.py).
"""

from __future__ import annotations

from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.task import Future

SLICE_S = 0.5


def spin(executor: Executor, until: Future | None = None) -> None:
    """Spin until shutdown, or until the future `until` is done; a shutdown raises
    ExternalShutdownException however it reaches the executor."""
    try:
        while executor.context.ok():
            if until is None:
                executor.spin_once(timeout_sec=SLICE_S)
            elif until.done():
                return
            else:
                executor.spin_until_future_complete(until, timeout_sec=SLICE_S)
        raise ExternalShutdownException()
    except _rclpy.RCLError:
        if executor.context.ok():
            raise  # a real rcl failure, not a shutdown
        raise ExternalShutdownException() from None
