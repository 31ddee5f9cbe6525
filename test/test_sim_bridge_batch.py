"""A sim bridge with num_envs N > 1: the env batch without ROS (ids unique across the envs,
seeds of their own, an env that ends restarts on its own while the others step, a reset in the
middle, an env that waits for its reset without auto_restart), and the node in groups over
real DDS (a batch per group, each stepped on its own actions); with N = 1 the node has the robot
interface's topics only (what one env and N envs share: test_sim_bridge.py)."""

import numpy as np
import pytest
from myoe_msgs.msg import ActionBatch, ObservationBatch
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.parameter import Parameter

from myoe_robot_interface import conversions, qos
from myoe_sim_bridge.env_batch import EnvBatch
from myoe_sim_bridge.envs.registry import make_env
from myoe_sim_bridge.sim_bridge_node import SimBridgeNode


def pointmass_batch(n: int, steps: int | list[int]) -> EnvBatch:
    lengths = steps if isinstance(steps, list) else [steps] * n
    return EnvBatch([make_env("pointmass", "reach", seed=EnvBatch.env_seed(0, i, n),
                              max_episode_steps=length) for i, length in enumerate(lengths)])


def test_each_env_has_its_own_ids_goals_and_restarts_on_its_own():
    batch = pointmass_batch(3, [2, 3, 3])
    first = batch.reset(seed=5)
    assert batch.keys == [(1, 0), (2, 0), (3, 0)] and all(o["is_first"] for o in first)
    goals = [tuple(np.round(o["goal"], 6)) for o in first]
    assert len(set(goals)) == 3, "every env its own seed, so its own goal"
    again = pointmass_batch(3, [2, 3, 3])
    assert [tuple(np.round(o["goal"], 6)) for o in again.reset(seed=5)] == goals, "seeded"
    zero = [np.zeros(batch.spec.action_dim, np.float32)] * 3
    batch.step(zero)
    obs, finished = batch.step(zero)
    assert obs[0]["is_last"] and not obs[1]["is_last"]
    assert [(f.env, f.episode_id, f.steps) for f in finished] == [(0, 1, 2)]
    obs, finished = batch.step(zero)  # env 0 restarts (its action ignored), 1 and 2 end
    assert obs[0]["is_first"] and batch.keys == [(4, 0), (2, 3), (3, 3)]
    assert [f.episode_id for f in finished] == [2, 3]
    obs, _ = batch.step(zero)
    assert batch.keys == [(4, 1), (5, 0), (6, 0)]
    with pytest.raises(ValueError, match="2 actions for 3 envs"):
        batch.step(zero[:2])  # the whole batch needs an action per env
    with pytest.raises(ValueError, match="2 actions from env 2 for 3 envs"):
        batch.step(zero[:2], 2)  # a group past the last env
    ends, finished = batch.interrupt()  # a reset in the middle: every episode ends here
    assert all(o["is_last"] for o in ends) and [f.episode_id for f in finished] == [4, 5, 6]
    batch.close()
    again.close()


def test_without_auto_restart_an_ended_env_waits_for_the_reset():
    """The bridge of one env (a hardware driver's behaviour): after the last observation the
    env is not restarted by the next step; stepping it is refused until a reset."""
    batch = pointmass_batch(1, 2)
    batch.auto_restart = False
    batch.reset(seed=1)
    zero = [np.zeros(batch.spec.action_dim, np.float32)]
    batch.step(zero)
    obs, finished = batch.step(zero)
    assert obs[0]["is_last"] and batch.waiting(0) and [f.steps for f in finished] == [2]
    with pytest.raises(ValueError, match="env 0's episode has ended: it waits for a reset"):
        batch.step(zero)
    assert batch.keys == [(1, 2)]
    assert batch.reset()[0]["is_first"] and batch.keys == [(2, 0)] and not batch.waiting(0)
    batch.close()


def overrides(**values):
    return [Parameter(name, value=value) for name, value in values.items()]


def start_bridge(ros, **params):
    values = dict(robot="pointmass", task="reach", max_episode_steps=3)
    values.update(params)
    return ros.add(SimBridgeNode(context=ros.context, parameter_overrides=overrides(**values)))


def test_a_bridge_in_groups_steps_each_group_on_its_own_actions(ros):
    """num_envs 4 in 2 groups: a batch per group (first_env 0 and 2); answering one group
    steps that group alone and publishes its next batch at once, while the other waits."""
    bridge = start_bridge(ros, num_envs=4, groups=2)
    client = ros.node("client")
    batches: list[ObservationBatch] = []
    client.create_subscription(ObservationBatch, "observation_batch", batches.append, qos.STEPS)
    pub = client.create_publisher(ActionBatch, "action_batch", qos.STEPS)
    ros.spin_until(lambda: bridge.topics.pub.get_subscription_count() > 0
                   and pub.get_subscription_count() > 0, 10, "matching")
    assert ros.call(client.create_client(Reset, "reset"), Reset.Request(seed=0)).success
    ros.spin_until(lambda: len(batches) >= 2, 10, "a batch per group")
    assert [(b.first_env, len(b.observations)) for b in batches] == [(0, 2), (2, 2)]
    ids = [o.episode_id for b in batches for o in b.observations]
    assert len(set(ids)) == 4

    def act(batch, first=None, count=2):
        obs = batch.observations
        msg = conversions.make_action_batch(
            np.zeros((count, 2), np.float32), episode_ids=[o.episode_id for o in obs][:count],
            steps=[o.step for o in obs][:count], stamp=client.get_clock().now().to_msg(),
            first_env=batch.first_env if first is None else first)
        pub.publish(msg)

    stats_client = client.create_client(Stats, "stats")

    def stats():
        got = ros.call(stats_client, Stats.Request())
        return dict(zip(got.keys, got.values))

    act(batches[1], first=1)  # not a group's first env: rejected
    act(batches[1], count=1)  # one action for a group of two: rejected
    ros.spin_until(lambda: stats()["rejected_actions"] == 2, 10, "the rejected count")
    act(batches[1])  # group 2 steps alone, twice; group 0 stays at step 0
    ros.spin_until(lambda: len(batches) >= 3, 10, "group 2's next batch")
    act(batches[2])
    ros.spin_until(lambda: len(batches) >= 4, 10, "group 2's batch after that")
    assert [(b.first_env, [o.step for o in b.observations]) for b in batches[2:]] == [
        (2, [1, 1]), (2, [2, 2])]
    assert bridge.batch.keys[:2] == [(ids[0], 0), (ids[1], 0)]
    act(batches[1])  # answers group 2's old step: stale
    ros.spin_until(lambda: stats()["stale_actions"] == 1, 10, "the stale count")
    act(batches[0])  # group 0 steps now
    ros.spin_until(lambda: len(batches) >= 5, 10, "group 0's next batch")
    assert batches[4].first_env == 0 and [o.step for o in batches[4].observations] == [1, 1]
    assert stats()["steps"] == 6


def test_groups_must_divide_num_envs(ros):
    with pytest.raises(ValueError, match="groups must divide num_envs"):
        start_bridge(ros, num_envs=4, groups=3)


def test_with_one_env_the_bridge_has_the_robot_interfaces_topics_only(ros):
    bridge = start_bridge(ros)

    def names() -> set[str]:
        return {name for name, _ in bridge.get_publisher_names_and_types_by_node(
            "sim_bridge", bridge.get_namespace())} | {
            name for name, _ in bridge.get_subscriber_names_and_types_by_node(
                "sim_bridge", bridge.get_namespace())}

    ros.spin_until(lambda: "/observation" in names() and "/action" in names(), 10,
                   "the bridge's topics")
    assert not {"/observation_batch", "/action_batch"} & names()
    answer = ros.call(ros.node("client").create_client(GetSpec, "get_spec"), GetSpec.Request())
    assert answer.num_envs == 1
