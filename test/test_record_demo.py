"""The record_demo node over real DDS: a stand-in robot publishes lockstep episodes, the node
records them, and the converted bag equals what was published. A recorder process killed with
SIGKILL mid-episode leaves every completed episode readable."""

import os
import signal
import subprocess
import sys
import time

import numpy as np
from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from myoe_agent.bags import converter, synthetic
from myoe_agent.bags.metadata import KEY_EPISODES, custom_json, read_metadata
from myoe_agent.nodes.record_demo import RecordDemoNode
from myoe_agent.tools.child_process import die_with_parent
from myoe_robot_interface import conversions

SPEC = synthetic.small_spec()
QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


class FakeRobot:
    """Serves get_spec and publishes prepared observations and actions (as bridge + expert)."""

    def __init__(self, ros, name="robot"):
        self.node = ros.node(name)
        self.node.create_service(GetSpec, "get_spec", self._spec)
        self.pub = {"observation": self.node.create_publisher(Observation, "observation", QOS),
                    "action": self.node.create_publisher(Action, "action", QOS)}
        self.pub_joints = self.node.create_publisher(JointState, "joint_states", QOS)
        self.ros = ros

    def _spec(self, request, response):
        response.spec = conversions.spec_to_msg(SPEC)
        return response

    def wait_for(self, subscribers=1, timeout=15):
        self.ros.spin_until(lambda: all(p.get_subscription_count() >= subscribers
                                        for p in self.pub.values()), timeout,
                            "the recorder to subscribe")

    def play(self, stream):
        for role, _, msg in stream:
            self.pub[role].publish(msg)
            if role == "observation":
                self.pub_joints.publish(JointState(name=["a"], position=[float(msg.step)]))
            self.ros.spin_for(0.003)


def published_rows(stream):
    return [conversions.observation_to_arrays(m) for r, _, m in stream if r == "observation"]


def test_recorder_node_records_what_the_robot_published(ros, tmp_path):
    robot = FakeRobot(ros)
    params = [Parameter("output", value=str(tmp_path / "demo")),
              Parameter("max_episodes", value=2), Parameter("close_delay_s", value=0.3)]
    node = ros.add(RecordDemoNode(context=ros.context, parameter_overrides=params))
    ros.spin_until(lambda: node.recorder is not None, 15, "the recorder to open its bag")
    robot.wait_for()
    streams = [synthetic.episode_stream(SPEC, e, 15, seed=e, success_from=9) for e in (3, 4)]
    stale = synthetic.episode_stream(SPEC, 2, 3, seed=9)[2:]  # the tail of an earlier episode
    robot.play(stale + streams[0] + streams[1])
    ros.spin_until(node.finished.done, 20, "two recorded episodes")
    assert node.recorder.dropped >= 1  # the stale tail was not recorded

    report = converter.read_episodes(tmp_path / "demo", progress=False)
    assert report.truncated == [] and len(report.episodes) == 2
    for converted, stream in zip(report.episodes, streams):
        rows = published_rows(stream)
        actions = [np.asarray(m.values, np.float32) for r, _, m in stream if r == "action"]
        episode = converted.episode
        for key in rows[0]:
            np.testing.assert_array_equal(episode[key], np.stack([r[key] for r in rows]), key)
        np.testing.assert_array_equal(episode["action"][:-1], np.stack(actions))
        assert not episode["action"][-1].any()
    info = read_metadata(tmp_path / "demo")
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert set(topics) == {"/observation", "/action", "/joint_states"}
    assert topics["/joint_states"]["message_count"] >= 30  # 32 published in the two episodes
    offered = topics["/observation"]["topic_metadata"]["offered_qos_profiles"]
    assert offered and offered[0]["reliability"] == "reliable"


def test_stop_service_ends_an_episode_early(ros, tmp_path):
    from std_srvs.srv import Trigger

    robot = FakeRobot(ros)
    params = [Parameter("output", value=str(tmp_path / "demo")),
              Parameter("close_delay_s", value=0.1)]
    node = ros.add(RecordDemoNode(context=ros.context, parameter_overrides=params))
    ros.spin_until(lambda: node.recorder is not None, 15, "the recorder to open its bag")
    robot.wait_for()
    client = robot.node.create_client(Trigger, "record_demo/stop_episode")
    stream = synthetic.episode_stream(SPEC, 7, 12, seed=1)
    robot.play(stream[:11])  # observations 0..5 and their actions
    ros.spin_until(lambda: node.recorder.current and node.recorder.current.last_step == 5, 5,
                   "step 5 to arrive")
    assert ros.call(client, Trigger.Request()).success
    robot.play(stream[11:])
    ros.spin_until(lambda: node.recorder.complete_episodes == 1, 5, "the episode to close")
    node.close()
    (converted,) = converter.read_episodes(tmp_path / "demo", progress=False).episodes
    assert len(converted.episode["reward"]) == 6 and converted.metadata["end"] == "stop_service"


def test_a_killed_recorder_leaves_its_completed_episodes_readable(ros, tmp_path):
    robot = FakeRobot(ros)
    bag = tmp_path / "demo"
    proc = subprocess.Popen(
        [sys.executable, "-m", "myoe_agent.tools.ros2_run", "myoe_agent", "record_demo",
         "--ros-args", "-p", f"output:={bag}", "-p", "close_delay_s:=1.0"],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, env=dict(os.environ),
        preexec_fn=die_with_parent())
    try:
        robot.wait_for(timeout=30)
        streams = [synthetic.episode_stream(SPEC, e, 10, seed=e) for e in range(3)]
        robot.play(streams[0] + streams[1] + streams[2][:9])  # the third stops at step 4

        def listed():
            return (bag / "metadata.yaml").exists() and len(
                custom_json(read_metadata(bag).get("custom_data"), KEY_EPISODES) or []) == 2

        ros.spin_until(listed, 15, "two finished episodes in metadata.yaml")
        # both whole as recorded: an episode's last action, which can be taken after its last
        # observation under load, came within close_delay_s (1 s; 0.1 s was too short beside a
        # busy machine, and the converter then skips the episode as incomplete)
        entries = custom_json(read_metadata(bag).get("custom_data"), KEY_EPISODES)
        assert [(e["episode_id"], e["complete"]) for e in entries] == [(0, True), (1, True)], \
            entries
        time.sleep(0.3)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
    report = converter.read_episodes(bag, progress=False)
    assert [c.metadata["episode_id"] for c in report.episodes] == [0, 1]
    assert any("never finished" in w for w in report.warnings)
