"""px100_driver when something goes wrong, on its emulated servo bus over real DDS: a reset that
cannot complete (a blocked joint), a servo overload mid-episode, a blocked joint on shutdown.
Each is logged with the joint, and the arm holds the position it measured, never an older
target."""

import numpy as np
import pytest
from myoe_msgs.srv import RebootServo, Reset
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger
from test_px100_driver import RATE, SLEEP, TARGET, client, driver

from myoe_px100_driver import xl430
from myoe_robot_interface.hardware.hardware_node import Phase

RESET = [0.0, -0.4, 0.6, 0.7, 0.0]  # px100.yaml's reset pose


def goals(node) -> np.ndarray:
    return xl430.ticks_to_rad([s.get(xl430.GOAL_POSITION, 4, signed=True)
                               for s in node.emulator.servos.values()])


def present(node) -> np.ndarray:
    return np.array([s.position for s in node.emulator.servos.values()])


def shut_down(ros, node) -> None:
    """What Ctrl-C does to the driver: its clean stop, then it is gone."""
    ros.executor.remove_node(node)
    ros.nodes.remove(node)
    node.destroy_node()


def test_a_reset_that_fails_holds_the_measured_position_and_says_why(ros, capfd):
    # 2 s: time for the free joints to arrive (at 1.5 rad/s), so the measured pose is still
    node, c = driver(ros, reset_pose=SLEEP, reset_timeout_s=2.0, max_episode_steps=10), client(ros)
    assert ros.call(c.cli_reset, Reset.Request()).success
    ros.spin_until(lambda: c.finished == 1, 10, "the first episode")  # towards TARGET
    ros.spin_for(0.3)
    held = goals(node)
    assert np.abs(held - SLEEP).max() > 0.3  # the last episode's hold is far from the reset
    node.emulator.block(2)  # the shoulder hits an obstacle
    answer = ros.call(c.cli_reset, Reset.Request())
    assert not answer.success
    assert "not reached within 2 s: shoulder is" in answer.message and "rad away" in answer.message
    measured = present(node)
    ros.spin_for(3 / RATE)  # the next ticks: the goal is where the arm was, not `held`
    np.testing.assert_allclose(goals(node), measured, atol=0.02)
    np.testing.assert_allclose(present(node), measured, atol=0.02)  # it stays there
    assert np.abs(measured - held).max() > 0.1  # (the old target would have shown)
    err = capfd.readouterr().err
    assert "reset failed: moving to the reset pose: not reached within 2 s: shoulder" in err
    sleep = ros.call(ros.node("operator").create_client(Trigger, "go_to_sleep"),
                     Trigger.Request())
    assert not sleep.success and "shoulder is" in sleep.message
    assert "go_to_sleep failed: moving to the sleep pose: not reached" in capfd.readouterr().err


def test_an_overload_ends_the_episode_as_a_failure_and_the_next_reset_asks_for_a_reboot(
        ros, capfd):
    node, c = driver(ros, max_episode_steps=500, reset_pose=RESET), client(ros)
    assert ros.call(c.cli_reset, Reset.Request()).success
    ros.spin_until(lambda: len(c.actions) >= 5, 5, "five actions")
    with node.emulator.lock:
        node.emulator.servos[3].fail(5)  # overload: the elbow's torque goes off
    ros.spin_until(lambda: c.finished == 1, 3, "the episode to end")
    last = c.episodes[0][-1]
    assert last.is_last and not last.success and not last.is_terminal
    assert len(c.episodes[0]) < 20
    ros.spin_for(3 / RATE)
    measured = present(node)
    ros.spin_for(3 / RATE)
    others = [0, 1, 3, 4]  # the other joints hold where they were, not at TARGET
    np.testing.assert_allclose(goals(node)[others], measured[others], atol=0.01)
    assert np.abs(measured[others] - TARGET[others]).max() > 0.05
    err = capfd.readouterr().err
    assert "hardware error on elbow (ID 3): overload" in err

    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success
    assert "elbow (ID 3): overload" in refused.message
    assert "reboot_servo (servo_id 3)" in refused.message
    assert "reset refused: hardware error on elbow (ID 3)" in capfd.readouterr().err
    reboot = ros.node("operator").create_client(RebootServo, "reboot_servo")
    assert ros.call(reboot, RebootServo.Request(servo_id=3)).success
    assert ros.call(c.cli_reset, Reset.Request()).success


def test_reboot_on_reset_reboots_the_failed_servo(ros):
    node, c = driver(ros, reboot_on_reset=True, reset_pose=RESET), client(ros)
    with node.emulator.lock:
        node.emulator.servos[5].fail(2)  # overheating gripper
    ros.spin_until(lambda: node.backend.servo_faults(), 3, "the alert in the cyclic read")
    answer = ros.call(c.cli_reset, Reset.Request())
    assert answer.success, answer.message
    assert node.emulator.servos[5].torque and node.backend.servo_faults() == {}


@pytest.mark.parametrize("blocked", [False, True])
def test_shutdown_sleeps_then_torque_off_but_a_blocked_joint_keeps_torque_on(
        ros, capfd, blocked):
    # a short timeout only where the pose cannot be reached: a loaded machine may be slow
    node, c = driver(ros, reset_pose=RESET, shutdown_mode="sleep",
                     reset_timeout_s=3.0 if blocked else 20.0), client(ros)
    assert ros.call(c.cli_reset, Reset.Request()).success
    if blocked:
        node.emulator.block(3)  # the elbow is caught
    shut_down(ros, node)
    servos = node.emulator.servos.values()
    err = capfd.readouterr().err
    if not blocked:
        assert not any(s.torque for s in servos), err  # on its rest: torque off
        return
    assert all(s.torque for s in servos), "torque went off away from the sleep pose"
    assert "the sleep pose: not reached within 3 s: elbow is" in err
    assert "torque stays ON" in err


def test_the_actor_retries_a_failed_reset_then_ends_the_run_with_the_drivers_reason(ros, capfd):
    pytest.importorskip("torch", reason="the actor needs the agent (test_no_torch.py)")
    from myoe_agent.nodes.actor import ActorNode

    node = driver(ros, reset_pose=RESET, reset_timeout_s=0.5)
    node.emulator.block(2)  # the shoulder cannot leave the sleep pose
    actor = ros.add(ActorNode(context=ros.context, parameter_overrides=[
        Parameter(k, value=v) for k, v in dict(
            preset="tiny", mode="eval", wait_for_weights=False, reset_retries=1,
            reset_retry_delay_s=0.2).items()]))
    ros.spin_until(actor.finished.done, 60, "the actor to give up")
    assert actor.finished.result() is False
    assert actor.failure.startswith("the robot's reset failed 2 times: moving to the reset "
                                    "pose: not reached within 0.5 s: shoulder is")
    err = capfd.readouterr().err
    assert err.count("reset failed: moving to the reset pose") == 2  # the driver, both times
    assert "reset failed (1/2)" in err and "ending the run" in err  # the actor
    assert actor.counts["env_steps"] == 0


def test_sigint_in_the_middle_of_a_reset_ends_at_the_sleep_pose_with_torque_off(ros):
    """The driver as its own process on an emulated bus of this one (its torque-enable
    registers read back here): Ctrl-C while a slow reset moves the arm stops that motion at its
    next period, then the sleep move gets its full time, then torque goes off."""
    import signal
    import subprocess
    import sys

    from myoe_px100_driver.emulator import DynamixelBusEmulator

    emu = DynamixelBusEmulator(dict(zip(range(1, 6), SLEEP)))
    argv = [sys.executable, "-m", "myoe_px100_driver.px100_node", "--ros-args", "-r",
            "__ns:=/sigint", "-p", f"port:={emu.port}", "-p", "latency_timer_ms:=50.0",
            "-p", "shutdown_mode:=sleep", "-p", "reset_speed_rad_s:=0.25",
            "-p", "control_rate_hz:=20.0"]
    proc = subprocess.Popen(argv, stderr=subprocess.PIPE, text=True)
    try:
        reset = ros.node("sigint_client").create_client(Reset, "/sigint/reset")
        assert reset.wait_for_service(timeout_sec=60.0), "the driver did not come up"
        answer = reset.call_async(Reset.Request())
        moved = lambda: max(abs(s.position - p) for s, p in zip(emu.servos.values(), SLEEP))  # noqa: E731
        ros.spin_until(lambda: moved() > 0.15, 30, "the reset motion to be under way")
        assert not answer.done(), "the reset ended before the interrupt: make it slower"
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=90)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        servos = list(emu.servos.values())
        emu.close()
    assert proc.returncode == 0, err
    assert "reset failed: moving to the reset pose: stopped (shutdown)" in err, err
    assert "not reached" not in err and "torque stays ON" not in err, err
    np.testing.assert_allclose([s.position for s in servos], SLEEP, atol=0.06)
    assert not any(s.torque for s in servos), "torque left on"


def test_a_servo_unplugged_and_plugged_back_is_rearmed_without_a_restart(ros, capfd):
    """The elbow unplugged mid-episode: the episode ends, the other joints keep coming with the
    elbow as NaN (never its last value), resets are refused; plugged back (power-cycled: torque
    off), it is re-armed after rearm_after_reads clean reads, its goal at where it is (no jump),
    and the next reset starts an episode."""
    from sensor_msgs.msg import JointState

    node, c = driver(ros, reset_pose=RESET, rearm_after_reads=3), client(ros)
    states = []
    ros.node("joint_watch").create_subscription(JointState, "joint_states", states.append, 50)
    assert ros.call(c.cli_reset, Reset.Request()).success
    ros.spin_until(lambda: len(c.episodes[-1]) >= 3, 10, "the episode under way")
    node.emulator.drop(3)
    ros.spin_until(lambda: node.episode.lost_joints.lost, 10, "the elbow lost")
    ros.spin_until(lambda: c.episodes[-1][-1].is_last, 10, "the episode's end")
    assert not c.episodes[-1][-1].success
    elbow = states[0].name.index("elbow")
    ros.spin_until(lambda: any(np.isnan(m.position[elbow]) for m in states), 20,
                   "a joint state with the elbow lost")
    first = next(i for i, m in enumerate(states) if np.isnan(m.position[elbow]))
    ros.spin_until(lambda: len(states) >= first + 10, 20, "joint states while the elbow is lost")
    for msg in states[first:first + 10]:  # from the first NaN on: never a stale value again
        assert np.isnan(msg.position[elbow])
        assert np.isfinite(np.delete(np.array(msg.position), elbow)).all()
    refused = ros.call(c.cli_reset, Reset.Request())
    assert not refused.success and "lost elbow: re-arm them first" in refused.message
    node.emulator.plug(3)
    elbow = node.emulator.servos[3]
    assert not elbow.torque, "a power-cycled servo comes back with torque off"
    ros.spin_until(lambda: not node.episode.lost_joints.lost, 20, "the elbow re-armed")
    assert elbow.torque
    goal = xl430.ticks_to_rad(elbow.get(xl430.GOAL_POSITION, 4, signed=True))
    assert abs(goal - elbow.position) < 0.02, "torque came on with the goal at where it is"
    err = capfd.readouterr().err
    assert "lost elbow: no answer" in err and "re-armed elbow (they answered 3 reads" in err
    assert ros.call(c.cli_reset, Reset.Request()).success
    ros.spin_until(lambda: c.episodes[-1][-1].is_last, 20, "an episode after the re-arm")
    assert node.phase is not Phase.FAULT


def test_with_rearm_after_reads_0_only_the_rearm_service_brings_a_servo_back(ros):
    node = driver(ros, rearm_after_reads=0)
    rearm = ros.node("rearm_client").create_client(Trigger, "rearm")
    assert ros.call(rearm, Trigger.Request()).message == "no joint is lost"
    node.emulator.drop(2)
    ros.spin_until(lambda: node.episode.lost_joints.lost, 10, "the shoulder lost")
    answer = ros.call(rearm, Trigger.Request())
    assert not answer.success and "shoulder still do not answer" in answer.message
    node.emulator.plug(2)
    ros.spin_for(1.0)  # answering again, but re-armed only when asked
    assert node.episode.lost_joints.lost
    answer = ros.call(rearm, Trigger.Request())
    assert answer.success and answer.message.startswith("re-armed shoulder")
    assert node.emulator.servos[2].torque and not node.episode.lost_joints.lost


def test_a_shutdown_with_a_servo_lost_holds_and_says_so(ros, capfd):
    node = driver(ros, shutdown_mode="sleep", reset_timeout_s=3.0)
    node.emulator.drop(3)
    ros.spin_until(lambda: node.episode.lost_joints.lost, 10, "the elbow lost")
    servos = [s for i, s in node.emulator.servos.items() if i != 3]
    shut_down(ros, node)
    err = capfd.readouterr().err
    assert "shutdown with elbow lost: no sleep move and torque stays ON" in err
    assert "not reached" not in err, "no sleep move tried with a joint it cannot see"
    assert all(s.torque for s in servos)
