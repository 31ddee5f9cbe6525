"""Fixtures and helpers for tests that run ROS 2 nodes in this process."""

from __future__ import annotations

import sys
import time
from collections.abc import Callable

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node

SWITCH_INTERVAL_S = 0.0002  # of the GIL, while a multi-threaded harness spins (see ros_mt)


class RosHarness:
    """One rclpy context with an in-process executor; nodes added here are spun together."""

    def __init__(self, threads: int = 1) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context) if threads == 1 else \
            MultiThreadedExecutor(num_threads=threads, context=self.context)
        self.nodes: list[Node] = []

    def node(self, name: str, **kwargs) -> Node:
        """A plain node in this harness's context, spun by its executor."""
        return self.add(Node(name, context=self.context, **kwargs))

    def add(self, node: Node) -> Node:
        self.executor.add_node(node)
        self.nodes.append(node)
        return node

    def spin_for(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.01)

    def spin_until(self, condition: Callable[[], bool], timeout: float = 10.0,
                   what: str = "the condition") -> float:
        """Spin until `condition()` holds; fail with `what` in the message after `timeout` s.
        Returns the seconds it took."""
        start = time.monotonic()
        while not condition():
            if time.monotonic() - start > timeout:
                pytest.fail(f"timed out after {timeout:.1f} s waiting for {what}", pytrace=False)
            self.executor.spin_once(timeout_sec=0.01)
        return time.monotonic() - start

    def call(self, client, request, timeout: float = 10.0):
        """Call a service from a client of one of this harness's nodes and wait for the answer."""
        if not client.wait_for_service(timeout_sec=timeout):
            pytest.fail(f"service {client.srv_name} did not appear within {timeout:.1f} s",
                        pytrace=False)
        future = client.call_async(request)
        self.spin_until(future.done, timeout, f"the answer of {client.srv_name}")
        return future.result()

    def shutdown(self) -> None:
        for node in self.nodes:
            self.executor.remove_node(node)
            node.destroy_node()
        self.executor.shutdown()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def ros():
    """A fresh rclpy context and executor for one test; everything is torn down after it."""
    harness = RosHarness()
    try:
        yield harness
    finally:
        harness.shutdown()


@pytest.fixture
def ros_mt():
    """Like `ros`, with a multi-threaded executor: for graphs whose nodes wait in callbacks
    (a replay sample waiting for inserts) while other callbacks must still run."""
    harness = RosHarness(threads=4)
    # rclpy's MultiThreadedExecutor busy-spins in Python while a ready entity waits for its
    # callback group (a node's callback running in a worker): the spinning thread then holds
    # the GIL for the whole switch interval (5 ms) each time another thread asks for it, and a
    # learner's training thread, which takes the GIL back after each small torch op, made
    # ~0.2 updates/s instead of ~50. A short interval hands the GIL over sooner.
    interval = sys.getswitchinterval()
    sys.setswitchinterval(SWITCH_INTERVAL_S)
    try:
        yield harness
    finally:
        sys.setswitchinterval(interval)
        harness.shutdown()
