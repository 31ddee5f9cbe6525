"""Spinning a node's executor until shutdown, where a shutdown that races the executor ends it
cleanly.

SIGINT/SIGTERM shut the rcl context down from rclpy's signal handler, at any moment; an executor
that is just building its next wait set then raises RCLError ("the given context is not
valid") instead of ExternalShutdownException, and the node would exit with status 1 on a
perfectly normal Ctrl-C (seen with the drivers' MultiThreadedExecutor under load).
"""

from __future__ import annotations

from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.task import Future


def spin(executor: Executor, until: Future | None = None) -> None:
    """executor.spin(), or spin_until_future_complete(until); a shutdown raises
    ExternalShutdownException however it reaches the executor."""
    try:
        if until is None:
            executor.spin()
        else:
            executor.spin_until_future_complete(until)
    except _rclpy.RCLError:
        if executor.context.ok():
            raise  # a real rcl failure, not a shutdown
        raise ExternalShutdownException() from None
