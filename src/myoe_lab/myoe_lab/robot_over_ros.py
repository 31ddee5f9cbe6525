"""A robot node over ROS as an env (env_api.SimEnv), so a policy in this process acts on the
sim bridge or a driver through their real interface: `get_spec`, `reset` (whose answer is the
episode's first observation) and the observation/action topics, in the node's namespace.
The episode loop stays the actor's own (core.loops.local_runner over this env); the policy
comparison of policy_agreement runs one checkpoint on two robot nodes this way.
"""

from __future__ import annotations

import queue
import threading
import time

import numpy as np
import rclpy
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from myoe_robot_interface import conversions, qos
from myoe_robot_interface.env_api import Obs
from myoe_robot_interface.spec import RobotSpec


class RobotOverRos:
    """The robot in `namespace` (e.g. /a0) as an env; `timeout_s` bounds every wait (a robot
    that does not answer is an error, never a hang)."""

    def __init__(self, namespace: str, timeout_s: float = 60.0) -> None:
        self.timeout_s = timeout_s
        self.context = Context()
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.node = rclpy.create_node("policy_client", namespace=namespace,
                                      context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.observations: queue.Queue[Observation] = queue.Queue()
        self.pub_action = self.node.create_publisher(Action, "action", qos.STEPS)
        self.node.create_subscription(Observation, "observation", self.observations.put,
                                      qos.STEPS)
        self.cli_spec = self.node.create_client(GetSpec, "get_spec")
        self.cli_reset = self.node.create_client(Reset, "reset")
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        self.spec: RobotSpec = conversions.msg_to_spec(
            self._call(self.cli_spec, GetSpec.Request()).spec)
        self.episode_id, self.step_index = -1, 0

    def _spin(self) -> None:
        while not self._stop.is_set() and self.context.ok():
            self.executor.spin_once(timeout_sec=0.05)

    def _call(self, client, request):
        name = client.srv_name
        if not client.wait_for_service(timeout_sec=self.timeout_s):
            raise TimeoutError(f"{name} is not there")
        future = client.call_async(request)
        end = time.monotonic() + self.timeout_s
        while not future.done():
            if time.monotonic() > end:
                client.remove_pending_request(future)
                raise TimeoutError(f"{name} did not answer in {self.timeout_s:.0f} s")
            time.sleep(0.01)
        return future.result()

    def reset(self, seed: int | None = None) -> Obs:
        answer = self._call(self.cli_reset, Reset.Request(seed=-1 if seed is None else seed))
        if not answer.success:
            raise RuntimeError(f"the robot refused the reset: {answer.message}")
        first = answer.observation
        self.episode_id, self.step_index = first.episode_id, first.step
        return conversions.observation_to_obs(first)

    def step(self, action: np.ndarray) -> Obs:
        self.pub_action.publish(conversions.make_action(
            action, episode_id=self.episode_id, step=self.step_index,
            stamp=self.node.get_clock().now().to_msg()))
        end = time.monotonic() + self.timeout_s
        while True:  # the episode's next observation (the reset's first may arrive again)
            left = end - time.monotonic()
            if left <= 0:
                raise TimeoutError(f"no observation after step {self.step_index} in "
                                   f"{self.timeout_s:.0f} s")
            try:
                msg = self.observations.get(timeout=left)
            except queue.Empty:
                continue
            if msg.episode_id == self.episode_id and msg.step > self.step_index:
                self.step_index = msg.step
                return conversions.observation_to_obs(msg)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)
