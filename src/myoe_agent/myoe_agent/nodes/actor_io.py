"""The actor's robot topics, for a robot of one env or of N (a sim bridge with num_envs N):
each turns what comes into episode rows for the node's one flow (ActorNode.on_rows, over
core.loops.actor_loop's observe_batch) and publishes its answer.

  one env:  sub  observation (myoe_msgs/Observation)        pub  action (myoe_msgs/Action)
  N envs:   sub  observation_batch (myoe_msgs/ObservationBatch)
            pub  action_batch (myoe_msgs/ActionBatch)

From a bridge that steps its envs in groups, each group's batch is answered on its own
(first_env says which envs it holds).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np
from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from rclpy.node import Node

from myoe_robot_interface import conversions, qos

# rows, episode ids, steps, first env
OnRows = Callable[[list[dict[str, np.ndarray]], list[int], list[int], int], None]
OnBad = Callable[[int, int, Exception], None]


class SingleIO:
    """A robot of one env (a hardware driver, or a sim bridge of one)."""

    def __init__(self, node: Node, on_rows: OnRows, on_bad: OnBad,
                 version: Callable[[], int]) -> None:
        self.node, self.on_rows, self.on_bad, self.version = node, on_rows, on_bad, version
        self.pub = node.create_publisher(Action, "action", qos.STEPS)
        self.sub = node.create_subscription(Observation, "observation", self.on_msg, qos.STEPS)

    def on_msg(self, msg: Observation) -> None:
        try:
            row = conversions.observation_to_arrays(msg)
        except conversions.ConversionError as err:
            self.on_bad(msg.episode_id, msg.step, err)
            return
        self.on_rows([row], [msg.episode_id], [msg.step], 0)

    def reply(self, actions: np.ndarray, ids: Sequence[int], steps: Sequence[int],
              first: int) -> None:
        self.pub.publish(conversions.make_action(
            actions[0], episode_id=ids[0], step=steps[0],
            stamp=self.node.get_clock().now().to_msg(), policy_version=self.version()))


class BatchIO:
    """A robot of N envs, in one batch or in groups."""

    def __init__(self, node: Node, on_rows: OnRows, on_bad: OnBad,
                 version: Callable[[], int]) -> None:
        self.node, self.on_rows, self.on_bad, self.version = node, on_rows, on_bad, version
        self.pub = node.create_publisher(ActionBatch, "action_batch", qos.STEPS)
        self.sub = node.create_subscription(ObservationBatch, "observation_batch",
                                            self.on_msg, qos.STEPS)

    def on_msg(self, msg: ObservationBatch) -> None:
        try:
            rows, ids, steps = conversions.observation_batch_to_rows(msg)
        except conversions.ConversionError as err:
            first = msg.observations[0] if msg.observations else None
            self.on_bad(first.episode_id if first else 0, first.step if first else 0, err)
            return
        self.on_rows(rows, ids, steps, int(msg.first_env))

    def reply(self, actions: np.ndarray, ids: Sequence[int], steps: Sequence[int],
              first: int) -> None:
        self.pub.publish(conversions.make_action_batch(
            actions, episode_ids=list(ids), steps=list(steps),
            stamp=self.node.get_clock().now().to_msg(), policy_version=self.version(),
            first_env=first))
