"""A minimal client of the robot interface: asks get_spec, calls reset, answers every
observation with an action from a policy function, and keeps what it saw. The drivers' tests
drive whole episodes with it, and it is a first-run check against a real arm (with a policy
that holds still, it moves nothing).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset
from rclpy.node import Node

from myoe_robot_interface import conversions, qos
from myoe_robot_interface.spec import RobotSpec

Policy = Callable[[Observation], np.ndarray | None]  # None: send no action this step


class EpisodeClient(Node):
    """Records observations by episode and the actions it sent; `policy=None` sends nothing."""

    def __init__(self, policy: Policy | None = None, name: str = "episode_client",
                 **kwargs) -> None:
        super().__init__(name, **kwargs)
        self.policy = policy
        self.episodes: list[list[Observation]] = []
        self.actions: list[Action] = []
        self.pub_action = self.create_publisher(Action, "action", qos.STEPS)
        self.sub_obs = self.create_subscription(Observation, "observation", self.on_observation,
                                                qos.STEPS)
        self.cli_spec = self.create_client(GetSpec, "get_spec")
        self.cli_reset = self.create_client(Reset, "reset")

    @property
    def finished(self) -> int:
        """Episodes seen to their is_last."""
        return sum(1 for e in self.episodes if e and e[-1].is_last)

    def on_observation(self, msg: Observation) -> None:
        if msg.is_first or not self.episodes:
            self.episodes.append([])
        self.episodes[-1].append(msg)
        if msg.is_last or self.policy is None:
            return
        values = self.policy(msg)
        if values is None:
            return
        action = conversions.make_action(values, episode_id=msg.episode_id, step=msg.step,
                                         stamp=self.get_clock().now().to_msg())
        self.actions.append(action)
        self.pub_action.publish(action)


def spec_from(answer: GetSpec.Response) -> RobotSpec:
    return conversions.msg_to_spec(answer.spec)
