"""The sim_bridge of one env and the scripted_expert node over real DDS: the driver's spec,
joint states and images on a Meta-World task, an unknown task refused, and an expert that
succeeds (what one env and N envs share, lockstep, bad and stale actions, episode ends and
resets: test_sim_bridge.py)."""

import numpy as np
import pytest
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState

from myoe_robot_interface import conversions, qos
from myoe_sim_bridge.expert_node import ExpertNode
from myoe_sim_bridge.sim_bridge_node import SimBridgeNode


def overrides(**values):
    return [Parameter(name, value=value) for name, value in values.items()]


class Client:
    """A test node speaking the robot interface from the actor's side."""

    def __init__(self, ros, cameras=()):
        self.ros = ros
        self.node = ros.node("client")
        self.observations, self.joints, self.images = [], [], []
        self.node.create_subscription(Observation, "observation", self.observations.append,
                                      qos.STEPS)
        self.node.create_subscription(JointState, "joint_states", self.joints.append, 10)
        for name in cameras:
            self.node.create_subscription(Image, f"camera/{name}/image_raw",
                                          self.images.append, 10)
        self.pub_action = self.node.create_publisher(Action, "action", qos.STEPS)
        self.cli_reset = self.node.create_client(Reset, "reset")
        self.cli_stats = self.node.create_client(Stats, "stats")

    def reset(self, seed=-1):
        answer = self.ros.call(self.cli_reset, Reset.Request(seed=seed))
        assert answer.success, answer.message
        return answer.observation

    def act(self, values, episode_id, step):
        self.pub_action.publish(conversions.make_action(
            np.asarray(values, np.float32), episode_id=episode_id, step=step,
            stamp=self.node.get_clock().now().to_msg()))

    def wait_for(self, count, what="observations"):
        self.ros.spin_until(lambda: len(self.observations) >= count, 20, f"{count} {what}")
        return self.observations[count - 1]

    def stats(self):
        answer = self.ros.call(self.cli_stats, Stats.Request())
        return dict(zip(answer.keys, answer.values))


def start_bridge(ros, **params):
    values = dict(robot="metaworld", task="button-press-v3")
    values.update(params)
    return ros.add(SimBridgeNode(context=ros.context, parameter_overrides=overrides(**values)))


def test_lockstep_with_spec_joint_states_and_images(ros):
    bridge = start_bridge(ros, cameras=["corner2"])
    client = Client(ros, cameras=["corner2"])
    spec = conversions.msg_to_spec(
        ros.call(client.node.create_client(GetSpec, "get_spec"), GetSpec.Request()).spec)
    assert (spec.robot, spec.task, spec.state_dim, spec.action_dim) == \
        ("metaworld", "button-press-v3", 39, 4)
    assert spec.camera_names == ("corner2",) and spec.control_rate_hz == 0.0
    ros.spin_until(lambda: bridge.topics.pub.get_subscription_count() > 0, 10, "matching")

    first = client.reset(seed=3)
    assert (first.step, first.is_first, first.is_last) == (0, True, False)
    assert client.wait_for(1).episode_id == first.episode_id
    for step in range(3):
        client.act([0.1, 0.0, 0.0, 0.0], first.episode_id, step)
        obs = client.wait_for(step + 2)
        assert (obs.episode_id, obs.step, obs.is_first) == (first.episode_id, step + 1, False)
        assert obs.reward == -1.0 and len(obs.state) == 39
        row = conversions.observation_to_arrays(obs)
        assert row["image/corner2"].shape == (64, 64, 3)
    ros.spin_until(lambda: len(client.joints) >= 4 and len(client.images) >= 4, 10,
                   "joint states and images")
    assert list(client.joints[-1].name) == [f"right_j{i}" for i in range(7)]
    assert len(client.joints[-1].position) == 7 and len(client.joints[-1].velocity) == 7
    assert client.images[-1].encoding == "rgb8" and client.images[-1].height == 64
    stats = client.stats()
    assert stats["steps"] == 3 and stats["episodes"] == 0 and stats["rejected_actions"] == 0


def test_unknown_task_fails_at_start_with_the_valid_ones(ros):
    with pytest.raises(ValueError, match="unknown robosuite task 'Stack'.*Door, Lift"):
        SimBridgeNode(context=ros.context,
                      parameter_overrides=overrides(robot="robosuite", task="Stack"))


def test_scripted_expert_drives_button_press_to_success(ros):
    start_bridge(ros, max_episode_steps=120, seed=5)
    expert = ros.add(ExpertNode(context=ros.context, parameter_overrides=overrides(
        episodes=2, robot="metaworld", task="button-press-v3")))
    ros.spin_until(expert.finished.done, 60, "the expert's two episodes")
    assert not expert.error
    assert expert.results == [(True, 120), (True, 120)]


def test_scripted_expert_refuses_another_robot(ros):
    start_bridge(ros)
    expert = ros.add(ExpertNode(context=ros.context, parameter_overrides=overrides(
        robot="kitchen")))
    ros.spin_until(expert.finished.done, 20, "the expert to give up")
    assert "expected robot 'kitchen'" in expert.error and not expert.results


def test_scripted_expert_ignores_an_episode_it_did_not_start(ros):
    bridge = start_bridge(ros, max_episode_steps=100)
    client = Client(ros)
    ros.spin_until(lambda: bridge.topics.pub.get_subscription_count() > 0, 10, "matching")
    first = client.reset()
    client.act([0, 0, 0, 0], first.episode_id, 0)
    client.wait_for(2)  # someone else's episode is under way ...
    expert = ros.add(ExpertNode(context=ros.context, parameter_overrides=overrides(episodes=1)))
    ros.spin_until(expert.finished.done, 60, "the expert's episode")
    # ... its reset ends that episode (is_last republished), which the expert does not count
    assert len(expert.results) == 1 and expert.results[0] == (True, 100)
    assert bridge.counts["episodes"] == 2
