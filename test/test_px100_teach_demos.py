"""Demos from the arm: the PX100 driver in teach mode (torque off, a "hand" moves the emulated
servos) recorded by record_demo and converted by the demo converter: every recorded action is
the next observed joint position, and the episodes come out as expert episodes."""

import numpy as np
from myoe_msgs.srv import Reset
from rclpy.parameter import Parameter
from test_px100_driver import LATENCY_MS

from myoe_agent.bags import converter
from myoe_agent.nodes.record_demo import RecordDemoNode
from myoe_px100_driver.px100_node import Px100Node

STEPS = 8


def test_teach_mode_demos_record_and_convert(ros, tmp_path):
    driver = ros.add(Px100Node(context=ros.context, parameter_overrides=[
        Parameter("emulate", value=True), Parameter("mode", value="teach"),
        Parameter("control_rate_hz", value=20.0), Parameter("max_episode_steps", value=STEPS),
        Parameter("reset_pose", value=[0.0, -1.88, 1.5, 0.8, 0.0]),
        Parameter("latency_timer_ms", value=LATENCY_MS)]))
    recorder = ros.add(RecordDemoNode(context=ros.context, parameter_overrides=[
        Parameter("output", value=str(tmp_path / "demos")), Parameter("max_episodes", value=2),
        Parameter("action_topic", value="demo_action"), Parameter("close_delay_s", value=0.3)]))
    ros.spin_until(lambda: recorder.recorder is not None, 15, "the recorder to open its bag")
    ros.spin_until(lambda: driver.pub_obs.get_subscription_count() >= 1
                   and driver.pub_action.get_subscription_count() >= 1, 15,
                   "the recorder to subscribe")
    reset = ros.node("teacher").create_client(Reset, "reset")
    for angle in (0.4, -0.4):
        assert ros.call(reset, Reset.Request()).success
        driver.emulator.servos[1].hand = angle  # the person turns the waist
        ros.spin_until(lambda: driver.phase.value == "done", 5, "the demo's end")
    ros.spin_until(recorder.finished.done, 10, "two recorded demos")

    report = converter.read_episodes(tmp_path / "demos", progress=False)
    assert len(report.episodes) == 2 and report.truncated == []
    for converted, angle in zip(report.episodes, (0.4, -0.4)):
        episode = converted.episode
        assert len(episode["state"]) == STEPS + 1 and episode["is_expert"].all()
        np.testing.assert_allclose(episode["action"][:-1], episode["state"][1:, :5], atol=1e-6)
        assert episode["state"][-1, 0] == np.float32(episode["action"][-2, 0])
        assert abs(episode["state"][-1, 0] - angle) < 0.05
