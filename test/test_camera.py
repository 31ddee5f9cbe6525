"""The OpenCV camera wrapper, the camera node, and a driver's camera option, with a video file
standing in for the camera (VideoCapture opens both the same way)."""

import cv2
import numpy as np
import pytest
from myoe_msgs.srv import Reset
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image

from myoe_px100_driver.px100_node import Px100Node
from myoe_robot_interface import conversions
from myoe_robot_interface.hardware.camera import Camera, CameraError
from myoe_robot_interface.hardware.camera_node import CameraNode
from myoe_robot_interface.hardware.episode_client import EpisodeClient


@pytest.fixture
def video(tmp_path):
    """Ten 80x60 frames: left half red, right half blue (BGR on disk)."""
    path = str(tmp_path / "camera.avi")
    writer = cv2.VideoWriter(path, cv2.VideoWriter_fourcc(*"MJPG"), 10, (80, 60))
    frame = np.zeros((60, 80, 3), np.uint8)
    frame[:, :40, 2] = 255
    frame[:, 40:, 0] = 255
    for _ in range(10):
        writer.write(frame)
    writer.release()
    return path


def check_rgb(image: np.ndarray, shape=(32, 48, 3)) -> None:
    assert image.shape == shape and image.dtype == np.uint8
    left, right = image[:, :shape[1] // 4].mean((0, 1)), image[:, -shape[1] // 4:].mean((0, 1))
    assert left[0] > 200 and left[2] < 50   # red, as RGB
    assert right[2] > 200 and right[0] < 50  # blue


def test_camera_gives_resized_rgb_frames(video):
    camera = Camera(video, height=32, width=48, fps=50.0, loop=True)
    try:
        check_rgb(camera.latest(timeout=2.0))
        assert camera.age() < 1.0
    finally:
        camera.close()


def test_a_missing_camera_is_a_clear_error(tmp_path):
    with pytest.raises(CameraError, match="cannot open camera.*video"):
        Camera(str(tmp_path / "no-such-camera"))
    with pytest.raises(ValueError, match="positive"):
        Camera("0", height=0)


def test_camera_node_publishes_images(ros, video):
    ros.add(CameraNode(context=ros.context, parameter_overrides=[
        Parameter("device", value=video), Parameter("rate_hz", value=20.0),
        Parameter("height", value=32), Parameter("width", value=48),
        Parameter("loop", value=True), Parameter("camera_name", value="wrist")]))
    images = []
    ros.node("viewer").create_subscription(Image, "camera/wrist/image_raw", images.append, 10)
    ros.spin_until(lambda: len(images) >= 3, 5, "three images")
    assert images[0].encoding == "rgb8" and images[0].header.frame_id == "wrist"
    check_rgb(conversions.image_to_array(images[-1]))


def test_a_driver_with_a_camera_fills_the_observation(ros, video):
    node = ros.add(Px100Node(context=ros.context, parameter_overrides=[
        Parameter("emulate", value=True), Parameter("camera_device", value=video),
        Parameter("camera_loop", value=True), Parameter("image_height", value=32),
        Parameter("image_width", value=48), Parameter("max_episode_steps", value=3),
        Parameter("control_rate_hz", value=20.0),
        Parameter("reset_pose", value=[0.0, -1.88, 1.5, 0.8, 0.0])]))
    assert node.spec.camera_names == ("front",) and node.spec.image_height == 32
    client = ros.add(EpisodeClient(lambda obs: np.array(obs.state[:5]), context=ros.context))
    images = []
    ros.node("viewer").create_subscription(Image, "camera/front/image_raw", images.append, 10)
    first = ros.call(client.cli_reset, Reset.Request()).observation
    assert list(first.camera_names) == ["front"]
    ros.spin_until(lambda: client.finished == 1, 5, "the episode")
    for obs in client.episodes[0]:
        check_rgb(conversions.observation_to_arrays(obs)["image/front"])
    assert len(images) >= 3
