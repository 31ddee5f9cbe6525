"""The sim bridge node over real DDS, with one env and with four (one control path: an env
batch, of one by default): lockstep stepping, bad and stale actions counted and changing
nothing, out-of-bounds actions clipped, the end of an episode (one env waits for the reset, as a
hardware driver does; a batch restarts an env on its own), and a reset in the middle that
republishes each env's current observation as its episode's last. The N-specific parts (the
driver's joint states and images, groups, the env batch without ROS) are in
test_sim_bridge_node.py and test_sim_bridge_batch.py."""

from __future__ import annotations

import numpy as np
import pytest
from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.parameter import Parameter

from myoe_robot_interface import conversions, qos
from myoe_sim_bridge.sim_bridge_node import SimBridgeNode

STEPS = 3  # per episode


class Client:
    """The actor's side of a bridge of `n` envs: the driver's topics for one, the batch topics
    for more; `batches` holds what came, one list of Observations per message."""

    def __init__(self, ros, n: int) -> None:
        self.ros, self.n = ros, n
        self.node = ros.node("client")
        self.batches: list[list[Observation]] = []
        if n == 1:
            self.node.create_subscription(Observation, "observation",
                                          lambda m: self.batches.append([m]), qos.STEPS)
            self.pub = self.node.create_publisher(Action, "action", qos.STEPS)
        else:
            self.node.create_subscription(ObservationBatch, "observation_batch",
                                          lambda m: self.batches.append(list(m.observations)),
                                          qos.STEPS)
            self.pub = self.node.create_publisher(ActionBatch, "action_batch", qos.STEPS)
        self.cli_reset = self.node.create_client(Reset, "reset")
        self.cli_stats = self.node.create_client(Stats, "stats")

    def reset(self, seed: int = -1) -> Observation:
        answer = self.ros.call(self.cli_reset, Reset.Request(seed=seed))
        assert answer.success, answer.message
        return answer.observation

    def act(self, obs: list[Observation], values=(0.0, 0.0), count: int | None = None,
            step_offset: int = 0) -> None:
        """Answer `obs` (one batch) with `values` in every env (`count` actions)."""
        count = count or len(obs)
        stamp = self.node.get_clock().now().to_msg()
        actions = np.array([values] * count, np.float32)
        if self.n == 1:
            self.pub.publish(conversions.make_action(
                actions[0], episode_id=obs[0].episode_id, step=obs[0].step + step_offset,
                stamp=stamp))
        else:
            self.pub.publish(conversions.make_action_batch(
                actions, episode_ids=[o.episode_id for o in obs][:count],
                steps=[o.step + step_offset for o in obs][:count], stamp=stamp))

    def wait_for(self, count: int) -> list[Observation]:
        self.ros.spin_until(lambda: len(self.batches) >= count, 20, f"{count} observations")
        return self.batches[count - 1]

    def stats(self) -> dict[str, float]:
        answer = self.ros.call(self.cli_stats, Stats.Request())
        return dict(zip(answer.keys, answer.values))


@pytest.fixture(params=[1, 4], ids=["one-env", "four-envs"])
def bridge(request, ros):
    node = ros.add(SimBridgeNode(context=ros.context, parameter_overrides=[
        Parameter("robot", value="pointmass"), Parameter("task", value="reach"),
        Parameter("max_episode_steps", value=STEPS), Parameter("num_envs", value=request.param)]))
    client = Client(ros, request.param)
    ros.spin_until(lambda: node.topics.pub.get_subscription_count() > 0
                   and client.pub.get_subscription_count() > 0, 10, "matching")
    return node, client


def test_lockstep_and_the_spec(ros, bridge):
    node, client = bridge
    answer = ros.call(client.node.create_client(GetSpec, "get_spec"), GetSpec.Request())
    assert answer.num_envs == client.n and answer.spec.robot == "pointmass"
    first = client.reset(seed=0)
    start = client.wait_for(1)
    assert len(start) == client.n and all(o.is_first and o.step == 0 for o in start)
    assert first.episode_id == start[0].episode_id
    assert len({o.episode_id for o in start}) == client.n  # unique across the envs
    for step in range(2):
        client.act(client.batches[-1])
        got = client.wait_for(step + 2)
        assert [o.step for o in got] == [step + 1] * client.n
        assert [o.episode_id for o in got] == [o.episode_id for o in start]
    stats = client.stats()
    assert stats["steps"] == 2 * client.n and stats["episodes"] == 0
    assert stats["num_envs"] == client.n and stats["episode_step"] == 2


def test_bad_and_stale_actions_are_counted_and_change_nothing(ros, bridge):
    node, client = bridge
    client.reset()
    start = client.wait_for(1)
    client.act(start, values=(0.0,))  # wrong size
    client.act(start, values=(np.nan, 0.0))  # not finite
    bad = 2
    if client.n > 1:
        client.act(start, count=1)  # one action for four envs
        bad += 1
    ros.spin_until(lambda: client.stats()["rejected_actions"] == bad, 10, "the rejected count")
    client.act(start, step_offset=5)  # another step: stale
    ros.spin_until(lambda: client.stats()["stale_actions"] == 1, 10, "the stale count")
    assert client.stats()["steps"] == 0 and node.batch.steps == [0] * client.n
    client.act(start, values=(5.0, -5.0))  # out of bounds: clipped, applied
    assert [o.step for o in client.wait_for(2)] == [1] * client.n


def test_the_end_of_an_episode_and_a_reset_in_the_middle(ros, bridge):
    node, client = bridge
    client.reset()
    for step in range(STEPS):
        client.act(client.wait_for(step + 1))
    ends = client.wait_for(STEPS + 1)
    assert all(o.is_last and o.step == STEPS for o in ends)
    ros.spin_until(lambda: client.stats()["episodes"] == client.n, 10, "the episode count")
    client.act(ends)  # after the last observation
    if client.n == 1:  # a driver's behaviour: the env waits for the reset
        ros.spin_until(lambda: client.stats()["stale_actions"] == 1, 10, "the stale count")
        assert len(client.batches) == STEPS + 1
        second = [client.reset()]
        client.wait_for(STEPS + 2)
    else:  # the batch restarts its envs on their own
        second = client.wait_for(STEPS + 2)
    assert all(o.is_first for o in second)
    assert {o.episode_id for o in second}.isdisjoint({o.episode_id for o in ends})
    client.act(client.batches[-1])
    middle = client.wait_for(STEPS + 3)
    count = len(client.batches)
    client.reset()  # in the middle of the second episodes
    client.wait_for(count + 2)  # their current observations again as the last, then the new
    republished, third = client.batches[count], client.batches[count + 1]
    assert [(o.episode_id, o.step, o.is_last) for o in republished] == [
        (o.episode_id, o.step, True) for o in middle]
    assert [o.header.stamp for o in republished] == [o.header.stamp for o in middle]
    assert all(o.is_first for o in third)
    assert client.stats()["episodes"] == 2 * client.n
