"""px100_driver on its emulated servo bus, over real DDS: whole episodes through the robot
interface, the safety layer at the node (clamp, NaN, watchdog, e-stop), a lost pseudo-terminal,
teaching, the success topic, reboot and the sleep pose."""

import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from myoe_msgs.msg import Action
from myoe_msgs.srv import GetSpec, RebootServo, Reset, Stats
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Bool
from std_srvs.srv import SetBool, Trigger

from myoe_px100_driver import xl430
from myoe_px100_driver.px100_node import Px100Node
from myoe_robot_interface import conversions
from myoe_robot_interface.hardware.episode_client import EpisodeClient, spec_from
from myoe_robot_interface.hardware.hardware_node import Phase
from myoe_robot_interface.hardware.messages import level_name

RATE, STEPS = 20.0, 15
TARGET = np.array([0.3, -0.3, 0.7, 0.8, 0.2])
SLEEP = [0.0, -1.88, 1.5, 0.8, 0.0]  # where the emulated arm starts
# The emulator is a thread of this process: on a loaded machine it can miss the default 34 ms
# reply window (as in test_px100_arm.py)
LATENCY_MS = 50.0


def driver(ros, **overrides) -> Px100Node:
    """The driver on its emulator; resets stay at the start pose unless a test moves."""
    values = {"emulate": True, "control_rate_hz": RATE, "max_episode_steps": STEPS,
              "reset_speed_rad_s": 4.0, "diagnostics_period_s": 0.2, "reset_pose": SLEEP,
              "latency_timer_ms": LATENCY_MS, **overrides}
    node = Px100Node(context=ros.context,
                     parameter_overrides=[Parameter(k, value=v) for k, v in values.items()])
    return ros.add(node)


def client(ros, policy=lambda obs: TARGET) -> EpisodeClient:
    return ros.add(EpisodeClient(policy, context=ros.context))


def run_episode(ros, c: EpisodeClient, timeout: float = 10.0) -> list:
    done = c.finished
    answer = ros.call(c.cli_reset, Reset.Request(seed=1))
    assert answer.success, answer.message
    ros.spin_until(lambda: c.finished > done, timeout, "the episode's is_last")
    return c.episodes[-1]


def test_whole_episodes_through_the_interface(ros):
    node, c = driver(ros, reset_pose=[0.0, -0.4, 0.6, 0.7, 0.0]), client(ros)
    joint_states = []
    ros.node("viewer").create_subscription(JointState, "joint_states", joint_states.append, 10)
    spec = spec_from(ros.call(c.cli_spec, GetSpec.Request()))
    assert (spec.robot, spec.task, spec.control_rate_hz) == ("px100", "block_picking", RATE)
    assert spec.joint_names == ("waist", "shoulder", "elbow", "wrist_angle", "gripper")
    assert (spec.action_dim, spec.state_dim, spec.max_episode_steps) == (5, 10, STEPS)
    np.testing.assert_allclose(spec.action_low, node.limits.lower, rtol=1e-6)

    started = time.monotonic()
    episodes = [run_episode(ros, c), run_episode(ros, c)]
    assert time.monotonic() - started >= 2 * STEPS / RATE * 0.8  # paced by the control rate
    for episode in episodes:
        assert [o.step for o in episode] == list(range(STEPS + 1))
        assert [o.is_first for o in episode] == [True] + [False] * STEPS
        assert [o.is_last for o in episode] == [False] * STEPS + [True]
        assert not any(o.is_terminal or o.success for o in episode)
        assert [o.reward for o in episode] == [0.0] + [-1.0] * STEPS
        assert len({o.episode_id for o in episode}) == 1
    assert episodes[0][0].episode_id != episodes[1][0].episode_id
    for action in c.actions:  # every action answers an observation it saw
        assert (action.episode_id, action.step) in {(o.episode_id, o.step)
                                                   for e in c.episodes for o in e}
    np.testing.assert_allclose(episodes[1][-1].state[:5], TARGET, atol=0.05)
    stats = ros.call(c.create_client(Stats, "stats"), Stats.Request())
    counters = dict(zip(stats.keys, stats.values))
    assert counters["episodes"] == 2 and counters["steps"] == 2 * STEPS
    assert counters["rejected_actions"] == 0
    assert counters["accepted"] + counters["stale_actions"] == len(c.actions)
    assert len(joint_states) >= 2 * STEPS
    assert list(joint_states[-1].name) == list(spec.joint_names)
    np.testing.assert_allclose(joint_states[-1].position, TARGET, atol=0.05)


def test_out_of_limit_and_nan_actions(ros):
    node, c = driver(ros, max_episode_steps=200), client(ros, policy=None)
    obs = ros.call(c.cli_reset, Reset.Request()).observation
    bad = conversions.make_action([np.nan, 0, 0, 0, 0], episode_id=obs.episode_id, step=0,
                                  stamp=obs.header.stamp)
    short = Action(episode_id=obs.episode_id, step=0, values=[0.1, 0.2])
    for msg in (bad, short):
        c.pub_action.publish(msg)
    ros.spin_until(lambda: node.counts["rejected_actions"] == 2, 5, "two rejections")
    assert node.gate.counts["accepted"] == 0  # neither reached the motors

    wide = conversions.make_action([9.0, -9.0, 9.0, 9.0, 9.0], episode_id=obs.episode_id,
                                   step=0, stamp=obs.header.stamp)
    servos = [node.emulator.servos[i] for i in (1, 2, 3, 4)]
    lower, upper = node.limits.lower[:4], node.limits.upper[:4]
    for _ in range(25):
        c.pub_action.publish(wide)
        ros.spin_for(1 / RATE)
        goals = xl430.ticks_to_rad([s.get(xl430.GOAL_POSITION, 4, signed=True) for s in servos])
        assert (goals >= lower - 2e-3).all() and (goals <= upper + 2e-3).all()
    np.testing.assert_allclose(goals[1:], [lower[1], upper[2], upper[3]], atol=2e-3)
    assert 0 < goals[0] < upper[0]  # the waist is still on its way, at the step limit
    assert node.gate.counts["clamped_position"] > 0 and node.gate.counts["clamped_step"] > 0


def test_stale_actions_hold_within_the_watchdog_time(ros):
    timeout = 0.3
    node, c = driver(ros, watchdog_timeout_s=timeout, max_episode_steps=200), client(ros)
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.actions) >= 5, 5, "five actions")
    c.policy = lambda obs: None  # the agent stops answering
    last_sent = time.monotonic()
    ros.spin_until(lambda: node.gate.counts["watchdog_holds"] == 1, 3, "the watchdog hold")
    held_after = time.monotonic() - last_sent
    assert timeout - 0.05 <= held_after <= timeout + 1 / RATE + 0.15
    ros.spin_for(2 / RATE)  # the tick that counted the hold may not have written it yet
    goals = [s.get(xl430.GOAL_POSITION, 4) for s in node.emulator.servos.values()]
    ros.spin_for(0.3)
    assert [s.get(xl430.GOAL_POSITION, 4) for s in node.emulator.servos.values()][:4] \
        == goals[:4]  # the arm holds still


def test_estop_disables_torque_and_blocks_resets_until_re_armed(ros):
    node, c = driver(ros, max_episode_steps=200), client(ros)
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.actions) >= 3, 5, "three actions")
    answer = ros.call(ros.node("operator").create_client(Trigger, "estop"), Trigger.Request())
    assert answer.success
    assert not any(s.torque for s in node.emulator.servos.values())
    ros.spin_until(lambda: c.finished == 1, 2, "the episode to end")
    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success and "torque_enable" in refused.message
    torque = ros.node("operator2").create_client(SetBool, "torque_enable")
    assert ros.call(torque, SetBool.Request(data=True)).success
    assert all(s.torque for s in node.emulator.servos.values())
    assert ros.call(c.cli_reset, Reset.Request()).success


def test_a_pty_closed_mid_run_faults_cleanly(ros):
    node, c = driver(ros, max_episode_steps=500), client(ros)
    diagnostics = []
    ros.node("monitor").create_subscription(DiagnosticArray, "/diagnostics", diagnostics.append,
                                            10)
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.actions) >= 3, 5, "three actions")
    node.emulator.hang_up()
    ros.spin_until(lambda: c.finished == 1, 3, "the episode to end with is_last")
    assert node.phase is Phase.FAULT and "lost" in node.fault_message
    ros.spin_until(lambda: any(level_name(d.status[0].level) == "error" for d in diagnostics),
                   3, "an error diagnostic")
    error = next(d.status[0] for d in diagnostics if level_name(d.status[0].level) == "error")
    assert "lost" in error.message and error.hardware_id == node.backend.port
    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success and "fault" in refused.message
    assert ros.call(c.cli_spec, GetSpec.Request()).spec.robot == "px100"  # still serving


def test_teach_mode_publishes_recovered_actions(ros):
    node = driver(ros, mode="teach")
    recorder = client(ros, policy=None)
    seen = []
    ros.node("recorder").create_subscription(Action, "demo_action", seen.append, 10)
    assert ros.call(recorder.cli_reset, Reset.Request()).success
    assert not any(s.torque for s in node.emulator.servos.values())
    for servo, angle in ((1, 0.5), (3, 0.9)):
        node.emulator.servos[servo].hand = angle  # a person moves the arm
    ros.spin_until(lambda: recorder.finished == 1, 5, "the demo's is_last")
    ros.spin_for(0.1)
    episode = recorder.episodes[0]
    assert [a.step for a in seen] == list(range(STEPS))
    for action in seen:  # the target of step t is the position observed at t + 1
        np.testing.assert_allclose(action.values, episode[action.step + 1].state[:5], atol=1e-6)
    assert episode[-1].state[0] == pytest.approx(0.5, abs=0.02)


def test_the_success_topic_ends_the_episode(ros):
    driver(ros, max_episode_steps=200)
    c = client(ros)
    judge = ros.node("judge").create_publisher(Bool, "task_success", 10)
    ros.call(c.cli_reset, Reset.Request())
    ros.spin_until(lambda: len(c.episodes[-1]) >= 4, 5, "four observations")
    judge.publish(Bool(data=True))
    ros.spin_until(lambda: c.finished == 1, 3, "the episode's end")
    last = c.episodes[0][-1]
    assert last.success and last.is_terminal and last.reward == 0.0
    assert not any(o.success for o in c.episodes[0][:-1])


def test_reboot_clears_a_hardware_error(ros):
    node = driver(ros)
    operator = ros.node("operator")
    with node.emulator.lock:
        node.emulator.servos[2].fail(5)
    ros.spin_until(lambda: node.backend.health()[0] == "error", 3,
                   "the alert in the cyclic read")
    answer = ros.call(operator.create_client(RebootServo, "reboot_servo"),
                      RebootServo.Request(servo_id=2))
    assert answer.success, answer.message
    assert node.backend.health() == ("ok", "") and node.emulator.servos[2].torque
    answer = ros.call(operator.create_client(RebootServo, "reboot_servo"),
                      RebootServo.Request(servo_id=42))
    assert not answer.success and "42" in answer.message


def test_go_to_sleep(ros):
    node = driver(ros, reset_pose=[0.3, -1.5, 1.2, 0.8, 0.0])
    c = client(ros)
    ros.call(c.cli_reset, Reset.Request())
    answer = ros.call(ros.node("operator").create_client(Trigger, "go_to_sleep"),
                      Trigger.Request())
    assert answer.success, answer.message
    np.testing.assert_allclose(node.backend.read().position, node.config["poses"]["sleep"],
                               atol=0.05)
