"""myoe_msgs over real DDS between two nodes: an observation with a 64x64 camera image, and a
custom service round trip."""

import numpy as np
from myoe_msgs.msg import Observation
from myoe_msgs.srv import GetSpec, Sample
from rclpy.qos import QoSProfile, ReliabilityPolicy

from myoe_agent import tensor_conversions
from myoe_robot_interface import conversions
from myoe_robot_interface.spec import RobotSpec


def test_observation_with_image_arrives_intact(ros):
    sender, receiver = ros.node("sender"), ros.node("receiver")
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received = []
    receiver.create_subscription(Observation, "observation", received.append, qos)
    publisher = sender.create_publisher(Observation, "observation", qos)

    rng = np.random.default_rng(0)
    image = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    state = rng.normal(size=39).astype(np.float32)
    sent = conversions.make_observation(
        {"state": state, "images": {"corner": image}, "goal": state[-3:], "reward": 1.5,
         "success": True, "is_first": False, "is_last": True, "is_terminal": False},
        episode_id=7, step=42, stamp=sender.get_clock().now().to_msg(), frame_id="sim")

    ros.spin_until(lambda: publisher.get_subscription_count() > 0, 10, "the subscriber to match")
    publisher.publish(sent)
    ros.spin_until(lambda: received, 10, "the observation to arrive")

    got = received[0]
    assert (got.episode_id, got.step, got.header.frame_id) == (7, 42, "sim")
    assert list(got.camera_names) == ["corner"]
    row = conversions.observation_to_arrays(got)
    np.testing.assert_array_equal(row["image/corner"], image)
    np.testing.assert_array_equal(row["state"], state)
    np.testing.assert_array_equal(row["goal"], state[-3:])
    assert row["reward"] == np.float32(1.5)
    assert row["success"] and row["is_last"] and not row["is_first"] and not row["is_terminal"]
    assert got.images[0].encoding == "rgb8" and got.images[0].height == 64


def test_custom_services_answer(ros):
    server, client_node = ros.node("spec_server"), ros.node("spec_client")
    spec = RobotSpec(robot="test", task="reach", state_dim=3, action_dim=2,
                     action_low=(-1.0, -1.0), action_high=(1.0, 1.0), camera_names=("front",),
                     joint_names=("a",), joint_lower=(-1.0,), joint_upper=(1.0,))

    def get_spec(request, response):
        response.spec = conversions.spec_to_msg(spec)
        return response

    def sample(request, response):
        batch = np.arange(request.batch_size * request.sequence_length, dtype=np.float32)
        response.ready = True
        response.batch.tensors = [tensor_conversions.array_to_tensor(
            "reward", batch.reshape(request.batch_size, request.sequence_length))]
        return response

    server.create_service(GetSpec, "get_spec", get_spec)
    server.create_service(Sample, "sample", sample)

    answer = ros.call(client_node.create_client(GetSpec, "get_spec"), GetSpec.Request())
    assert conversions.msg_to_spec(answer.spec) == spec

    request = Sample.Request(table="main", batch_size=3, sequence_length=4)
    answer = ros.call(client_node.create_client(Sample, "sample"), request)
    assert answer.ready
    arrays = tensor_conversions.tensors_to_arrays(answer.batch.tensors)
    np.testing.assert_array_equal(arrays["reward"], np.arange(12, dtype=np.float32).reshape(3, 4))


def test_an_observation_message_reads_back_as_the_dict_it_was_made_from():
    image = np.arange(4 * 5 * 3, dtype=np.uint8).reshape(4, 5, 3)
    made = {"state": np.array([0.5, -1.0], np.float32), "images": {"front": image},
            "goal": np.array([2.0], np.float32), "reward": -1.0, "success": False,
            "is_first": True, "is_last": False, "is_terminal": False}
    msg = conversions.make_observation(made, episode_id=3, step=0,
                                       stamp=Observation().header.stamp)
    back = conversions.observation_to_obs(msg)
    assert set(back) == set(made) and list(back["images"]) == ["front"]
    np.testing.assert_array_equal(back["images"]["front"], image)
    np.testing.assert_array_equal(back["state"], made["state"])
    np.testing.assert_array_equal(back["goal"], made["goal"])
    assert back["reward"] == -1.0 and back["is_first"] and not back["is_last"]
