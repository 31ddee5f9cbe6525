"""sevenbot_driver on its emulated controller, over real DDS: whole reach episodes through the
robot interface, success within tolerance, e-stop to forceless, teaching, a lost pseudo-terminal
and the check of the 1-degree resolution."""

import time

import numpy as np
import pytest
from myoe_msgs.msg import Action
from myoe_msgs.srv import GetSpec, Reset
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from myoe_7bot_driver import sevenbot_protocol as proto
from myoe_7bot_driver.sevenbot_node import SevenBotNode
from myoe_robot_interface.hardware.episode_client import EpisodeClient, spec_from
from myoe_robot_interface.hardware.hardware_node import Phase

RATE, STEPS = 20.0, 12
TARGET = [0.3, 0.2, 0.1, 0.0, -0.2, 0.1]
START = [0.0] * 7  # the emulated arm starts at the sleep pose, all servos at 90 degrees


def driver(ros, **overrides) -> SevenBotNode:
    values = {"emulate": True, "control_rate_hz": RATE, "max_episode_steps": STEPS,
              "reset_speed_rad_s": 1.0, "target": TARGET, "reset_pose": START, **overrides}
    return ros.add(SevenBotNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in values.items()]))


def client(ros, policy) -> EpisodeClient:
    return ros.add(EpisodeClient(policy, context=ros.context))


def run_episode(ros, c: EpisodeClient) -> list:
    done = c.finished
    answer = ros.call(c.cli_reset, Reset.Request(seed=3))
    assert answer.success, answer.message
    ros.spin_until(lambda: c.finished > done, 10, "the episode's is_last")
    return c.episodes[-1]


def test_episodes_run_to_the_length_when_the_target_is_not_reached(ros):
    driver(ros)
    c = client(ros, policy=lambda obs: np.array(START))  # stays away from the target
    spec = spec_from(ros.call(c.cli_spec, GetSpec.Request()))
    assert (spec.robot, spec.task, spec.action_dim, spec.goal_dim) == ("7bot", "reach", 7, 6)
    assert spec.state_dim == 13 and spec.state_names[-1] == "target.wrist_yaw"
    started = time.monotonic()
    for episode in (run_episode(ros, c), run_episode(ros, c)):
        assert [o.step for o in episode] == list(range(STEPS + 1))
        assert [o.is_last for o in episode] == [False] * STEPS + [True]
        assert not episode[-1].is_terminal and not any(o.success for o in episode)
        np.testing.assert_allclose(episode[0].goal, TARGET, rtol=1e-6)
        np.testing.assert_allclose(episode[0].state[7:], TARGET, rtol=1e-6)
        assert {o.reward for o in episode[1:]} == {-1.0}
    assert time.monotonic() - started >= 2 * STEPS / RATE * 0.8


def test_reaching_the_target_succeeds_and_ends_the_episode(ros):
    driver(ros, max_episode_steps=100)
    c = client(ros, policy=lambda obs: np.array(TARGET + [0.0]))
    episode = run_episode(ros, c)
    last = episode[-1]
    assert last.success and last.is_terminal and last.reward == 0.0
    assert len(episode) < 101
    error = np.abs(np.array(last.state[:6]) - TARGET).max()
    assert error <= np.radians(5.0) + 1e-6


def test_dense_reward_is_minus_the_largest_joint_error(ros):
    driver(ros, reward_type="dense")
    c = client(ros, policy=lambda obs: np.array(START))
    episode = run_episode(ros, c)
    for obs in episode[1:]:
        expected = -np.abs(np.array(obs.state[:6]) - np.array(obs.goal)).max()
        assert obs.reward == pytest.approx(expected, abs=1e-5)


def test_estop_makes_the_arm_forceless(ros):
    node = driver(ros, max_episode_steps=200)
    c = client(ros, policy=lambda obs: np.array(TARGET + [0.0]))
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.actions) >= 3, 5, "three actions")
    answer = ros.call(ros.node("operator").create_client(Trigger, "estop"), Trigger.Request())
    assert answer.success, answer.message
    assert node.emulator.status == proto.STATUS_FORCELESS and node.phase is Phase.TORQUE_OFF
    ros.spin_until(lambda: c.finished == 1, 2, "the episode to end")


def test_teach_mode_is_forceless_and_publishes_recovered_actions(ros):
    node = driver(ros, mode="teach", teach_lookahead_steps=2)
    recorder = client(ros, policy=None)
    seen = []
    ros.node("recorder").create_subscription(Action, "demo_action", seen.append, 10)
    assert ros.call(recorder.cli_reset, Reset.Request()).success
    assert node.emulator.status == proto.STATUS_FORCELESS
    node.emulator.hand = np.array([120, 100, 90, 90, 70, 90, 90], float)
    ros.spin_until(lambda: recorder.finished == 1, 5, "the demo's is_last")
    ros.spin_for(0.1)
    episode = recorder.episodes[0]
    assert [a.step for a in seen] == list(range(STEPS))
    for action in seen:  # lookahead 2: the target of step t is the position at t + 2
        later = episode[min(action.step + 2, STEPS)]
        np.testing.assert_allclose(action.values, later.state[:7], atol=1e-6)
    assert episode[-1].state[0] == pytest.approx(np.radians(30), abs=1e-5)


def test_a_pty_closed_mid_run_faults_cleanly(ros):
    node = driver(ros, max_episode_steps=500)
    c = client(ros, policy=lambda obs: np.array(START))
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.actions) >= 3, 5, "three actions")
    node.emulator.hang_up()
    ros.spin_until(lambda: c.finished == 1, 3, "the episode to end with is_last")
    assert node.phase is Phase.FAULT and "lost" in node.fault_message
    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success and "fault" in refused.message


def test_a_rate_finer_than_one_degree_per_tick_is_refused(ros):
    with pytest.raises(ValueError, match="1-degree resolution"):
        driver(ros, control_rate_hz=100.0, reset_speed_rad_s=0.5, watchdog_timeout_s=0.5)


def test_an_arm_that_goes_silent_is_lost_then_rearmed_when_it_answers(ros, capfd):
    """The 7Bot's link is the whole arm: silent on a port still open, every joint is lost
    (NaN), the episode ends and resets are refused; answering again, it is re-armed after
    rearm_after_reads clean reads, holding where it is, and a reset starts an episode."""
    from sensor_msgs.msg import JointState

    node = driver(ros, rearm_after_reads=3)
    c = client(ros, lambda obs: None)
    states = []
    ros.node("joint_watch").create_subscription(JointState, "joint_states", states.append, 50)
    assert ros.call(c.cli_reset, Reset.Request()).success
    node.emulator.silent = True
    ros.spin_until(lambda: node.episode.lost_joints.lost, 20, "the arm lost")
    ros.spin_until(lambda: c.episodes[-1][-1].is_last, 10, "the episode's end")
    seen = len(states)
    ros.spin_until(lambda: len(states) >= seen + 3, 20, "joint states while it is silent")
    assert all(np.isnan(msg.position).all() for msg in states[seen:seen + 3])
    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success and "re-arm them first" in refused.message
    node.emulator.silent = False
    ros.spin_until(lambda: not node.episode.lost_joints.lost, 20, "the arm re-armed")
    assert node.emulator.status == proto.STATUS_SERVO
    assert "re-armed" in capfd.readouterr().err
    assert ros.call(c.cli_reset, Reset.Request()).success
    assert node.phase is not Phase.FAULT
