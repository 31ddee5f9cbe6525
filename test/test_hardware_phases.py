"""The hardware driver's episode state machine and reset sequence without ROS or DDS: a fake arm,
a fake clock, the outputs and the log kept in lists. Phases from reset to is_last, actions
through the safety layer, the watchdog hold, a reset that fails or is refused, e-stop, teach
mode, a servo overload, serial errors and the fault, and the clean stop (the failure table of
docs/real_robot.md, which test_px100_failures.py checks over DDS on the emulated PX100)."""

import subprocess
import sys

import numpy as np
import pytest

from myoe_robot_interface.hardware.backend import (
    HardwareTask,
    JointReading,
    RobotBackend,
    SerialFault,
)
from myoe_robot_interface.hardware.episode_phases import EpisodeMachine, EpisodeSettings, Phase
from myoe_robot_interface.hardware.reset_sequence import ResetSequence
from myoe_robot_interface.hardware.safety import ActionGate, JointLimits, SafetyLimiter

LIMITS = JointLimits(names=("a", "b", "c"), lower=np.full(3, -1.0), upper=np.full(3, 1.0),
                     max_velocity=np.full(3, 2.0))  # 0.2 rad per tick at 10 Hz
PERIOD, WATCHDOG, STEPS = 0.1, 0.25, 5
START = np.zeros(3)
RESET = np.array([0.2, -0.2, 0.1])  # 4 periods away at the reset speed, 0.5 rad/s
SLEEP = np.array([0.0, 0.3, 0.0])
FAR = np.array([0.9, 0.0, 0.0])


class FakeArm(RobotBackend):
    """Joints go exactly where they are sent while the torque is on, except `stuck` ones and
    servos in `faults` (IDs 1-3 for joints a-c); `fail` holds faults the next calls raise."""

    def __init__(self, position=START):
        self.limits, self.port, self.stats = LIMITS, "/dev/fake", {"transactions": 0}
        self.position = np.array(position, float)
        self.torque, self.torque_calls, self.sent = True, [], []
        self.stuck, self.faults, self.fail = set(), set(), []
        self.reads = 0

    def _call(self):
        self.stats["transactions"] += 1
        if self.fail:
            raise self.fail.pop(0)

    def read(self):
        self._call()
        self.reads += 1
        return JointReading(self.position.copy(), np.zeros(3), np.zeros(3), stamp=0.0)

    def write(self, targets):
        self._call()
        self.sent.append(np.array(targets))
        for k in range(3):
            if self.torque and k not in self.stuck and k + 1 not in self.faults:
                self.position[k] = targets[k]

    def set_torque(self, enabled):
        self._call()
        self.torque = enabled
        self.torque_calls.append(enabled)

    def close(self):
        pass

    def servo_name(self, servo_id):
        return f"{LIMITS.names[servo_id - 1]} (ID {servo_id})"

    def servo_faults(self):
        return {i: f"{self.servo_name(i)}: overload" for i in sorted(self.faults)}

    def recover(self, servo_id):
        self._call()
        self.faults.discard(servo_id)

    def health(self):
        return ("error", "overload") if self.faults else ("ok", "")


class FakeTask(HardwareTask):
    name, goal_description, state_names = "hold", "", ("a", "b", "c")

    def __init__(self):
        self.succeed, self.resets = False, 0

    def reset(self, rng):
        self.resets += 1

    def state(self, reading):
        return reading.position.astype(np.float32)

    def success(self, reading):
        return self.succeed


class Outputs:
    def __init__(self):
        self.joint_states, self.observations, self.demo_actions = [], [], []
        self.diagnostics = 0

    def publish_joint_state(self, reading):
        self.joint_states.append(reading.position.copy())

    def publish_observation(self, obs, episode_id, step):
        self.observations.append(dict(obs, episode_id=episode_id, step=step))
        return self.observations[-1]

    def publish_demo_action(self, target, episode_id, step):
        self.demo_actions.append((episode_id, step, np.array(target)))

    def publish_diagnostics(self):
        self.diagnostics += 1


class Log:
    def __init__(self):
        self.lines = []

    def info(self, text, **_):
        self.lines.append(("info", text))

    def warn(self, text, **_):
        self.lines.append(("warn", text))

    def error(self, text, **_):
        self.lines.append(("error", text))

    def said(self, level, start):
        return [t for lv, t in self.lines if lv == level and t.startswith(start)]


class FakeClock:
    """Seconds that move only when a tick or a motion's sleep moves them."""

    def __init__(self):
        self.t, self.on_sleep = 100.0, None

    def now(self):
        return self.t

    def sleep(self, seconds):
        self.t += seconds
        if self.on_sleep is not None:
            self.on_sleep()


class Rig:
    """One arm with its machine and reset sequence."""

    def __init__(self, position=START, **settings):
        values = {"max_episode_steps": STEPS, "reset_tolerance_rad": 0.01,
                  "reset_timeout_s": 1.0, **settings}
        self.arm, self.task, self.out, self.log = FakeArm(position), FakeTask(), Outputs(), Log()
        self.clock = FakeClock()
        gate = ActionGate(SafetyLimiter(LIMITS, PERIOD), WATCHDOG)
        self.machine = EpisodeMachine(self.arm, self.task, gate, EpisodeSettings(**values),
                                      self.out, self.log, self.clock, episode_id=7)
        self.resets = ResetSequence(self.machine, RESET, lambda: SLEEP)

    def tick(self, n=1):
        for _ in range(n):
            self.clock.t += PERIOD
            self.machine.on_control_tick()

    def act(self, values, step=None):
        m = self.machine
        m.on_action(m.episode_id, m.step if step is None else step, lambda: np.array(values))

    def episode(self):
        """The observations of the newest episode."""
        obs = self.out.observations
        first = max(i for i, o in enumerate(obs) if o["is_first"])
        return obs[first:]


def test_an_episode_goes_from_reset_to_is_last_then_holds_until_the_next_reset():
    rig = Rig()
    assert rig.machine.phase is Phase.IDLE
    rig.tick(3)
    assert rig.out.observations == [] and len(rig.out.joint_states) == 3  # idle: joints only

    answer = rig.resets.reset(seed=1)
    assert answer.success and answer.message == "episode 8 started"
    assert answer.observation["is_first"] and answer.observation["step"] == 0
    assert rig.machine.phase is Phase.RUNNING and rig.task.resets == 1
    np.testing.assert_allclose(rig.arm.position, RESET, atol=0.01)
    rig.tick(STEPS)
    episode = rig.episode()
    assert [o["step"] for o in episode] == list(range(STEPS + 1))
    assert [o["is_last"] for o in episode] == [False] * STEPS + [True]
    assert [o["reward"] for o in episode] == [0.0] + [-1.0] * STEPS
    assert not any(o["is_terminal"] or o["success"] for o in episode)
    assert rig.machine.phase is Phase.DONE

    rig.tick(3)  # done: no observations, the arm holds where it is
    assert len(rig.out.observations) == STEPS + 1
    np.testing.assert_allclose(rig.arm.sent[-1], rig.arm.position)
    counters = rig.machine.counters()
    assert (counters["episodes"], counters["steps"], counters["episode_id"]) == (1, STEPS, 8)
    assert counters["transactions"] == rig.arm.stats["transactions"]
    assert rig.resets.reset().success and rig.machine.episode_id == 9


@pytest.mark.parametrize("end_on_success", [True, False])
def test_success_ends_the_episode_as_terminal_unless_told_not_to(end_on_success):
    rig = Rig(end_on_success=end_on_success)
    rig.resets.reset()
    rig.tick(2)
    rig.task.succeed = True
    rig.tick(1)
    last = rig.out.observations[-1]
    assert last["success"] and last["reward"] == 0.0 and last["step"] == 3
    assert last["is_last"] is end_on_success and last["is_terminal"] is end_on_success
    assert rig.machine.phase is (Phase.DONE if end_on_success else Phase.RUNNING)


def test_actions_are_clamped_and_stale_late_or_malformed_ones_counted():
    rig = Rig()
    rig.act(FAR)  # no episode yet
    assert rig.machine.counts["stale_actions"] == 1
    rig.resets.reset()
    m = rig.machine
    m.on_action(m.episode_id - 1, 0, lambda: FAR)  # the previous episode's
    assert m.counts["stale_actions"] == 2 and m.gate.counts["accepted"] == 0
    rig.act(FAR)  # written at once: 0.2 rad around the last reading (RESET) at most
    np.testing.assert_allclose(rig.arm.sent[-1], [0.4, 0.0, 0.0])
    rig.tick()
    np.testing.assert_allclose(rig.arm.sent[-1], [0.6, 0.0, 0.0])  # and again at each tick
    for bad in ([np.nan, 0.0, 0.0], [0.1]):
        rig.act(bad)
    assert m.counts["rejected_actions"] == 2 and m.gate.counts["accepted"] == 1
    assert len(rig.log.said("error", "action for step 1 rejected, not applied")) == 2
    np.testing.assert_allclose(rig.arm.sent[-1], [0.6, 0.0, 0.0])  # nothing written for them
    rig.tick()
    np.testing.assert_allclose(rig.arm.sent[-1], [0.8, 0.0, 0.0])  # still the good one
    rig.act(-FAR, step=0)  # answers an older observation: applied all the same
    assert m.counts["late_actions"] == 1 and m.gate.counts["accepted"] == 2


def test_an_action_shows_in_the_next_observation_and_many_per_period_move_one_step():
    """An action is written when it arrives, so the observation of the next tick shows where
    it took the arm (as a lockstep simulation's does); more actions before that tick are all
    limited around the same reading, so the arm moves one step per period, not one per action."""
    rig = Rig()
    rig.resets.reset()
    start = rig.machine.last_reading.position.copy()
    target = start + np.array([0.1, 0.0, 0.0])
    rig.act(target)
    rig.tick()
    np.testing.assert_allclose(rig.out.observations[-1]["state"], target, atol=1e-6)
    here = rig.arm.position.copy()
    for k in range(1, 6):  # five actions within one period, each 0.5 rad further on
        rig.act(here + np.array([0.5 * k, 0.0, 0.0]))
    np.testing.assert_allclose(rig.arm.position, here + np.array([0.2, 0.0, 0.0]))  # one step
    before = rig.arm.position.copy()
    rig.tick()  # observes, then writes the newest action again: 0.2 rad further at most
    np.testing.assert_allclose(rig.out.observations[-1]["state"], before)
    np.testing.assert_allclose(rig.arm.position, before + np.array([0.2, 0.0, 0.0]))
    assert rig.out.observations[-1]["step"] == 2


def test_the_watchdog_holds_where_the_arm_is_at_the_third_tick_after_the_last_action():
    rig = Rig(max_episode_steps=100)
    rig.resets.reset()
    rig.act(FAR)  # written at once, then by every tick: 0.2 rad per period toward FAR
    rig.tick()
    assert not rig.machine.gate.holding and rig.machine.health() == ("ok", "running")
    rig.tick()  # 0.2 s since the last action: still applied
    assert rig.machine.gate.counts["watchdog_holds"] == 0
    held = rig.arm.position.copy()
    rig.tick()  # 0.3 s > 0.25 s: hold the position measured now
    assert rig.machine.gate.counts["watchdog_holds"] == 1
    rig.tick(3)
    for target in rig.arm.sent[-4:]:
        np.testing.assert_allclose(target, held)
    assert held[0] < FAR[0] - 0.05  # on its way when the hold began (the target would show)
    assert rig.machine.health() == ("ok", "running, holding (no fresh action)")
    rig.act(FAR)
    rig.tick()
    assert not rig.machine.gate.holding and rig.arm.sent[-1][0] > held[0]


def test_a_reset_that_fails_ends_the_old_episode_holds_the_measured_position_and_says_why():
    rig = Rig(max_episode_steps=100)
    rig.resets.reset()
    for _ in range(2):
        rig.act(-FAR)
        rig.tick()
    old_target = rig.arm.sent[-1].copy()
    rig.arm.stuck = {1}  # joint b is blocked
    answer = rig.resets.reset()
    assert not answer.success and answer.observation is None
    assert answer.message.startswith("moving to the reset pose: not reached within 1 s: "
                                     "b is ") and "rad away" in answer.message
    assert rig.log.said("error", f"reset failed: {answer.message}; holding where the arm is")
    assert rig.episode()[-1]["is_last"] and rig.machine.phase is Phase.DONE
    assert rig.machine.episode_id == 8  # no new episode
    measured = rig.arm.position.copy()
    rig.tick(3)
    np.testing.assert_allclose(rig.arm.sent[-1], measured)  # not the old target
    assert np.abs(measured - old_target).max() > 0.1
    sleep_ok, sleep_message = rig.resets.go_to_sleep()
    assert not sleep_ok and "b is" in sleep_message
    assert rig.log.said("error", "go_to_sleep failed: moving to the sleep pose: not reached")


def test_an_estop_ends_the_episode_turns_torque_off_and_refuses_resets_until_re_armed():
    rig = Rig(max_episode_steps=100)
    rig.resets.reset()
    rig.tick(2)
    sent = len(rig.arm.sent)
    assert rig.machine.estop() == (True, "torque off (e-stop); torque_enable true re-arms")
    assert rig.log.said("error", "E-STOP: torque off") and not rig.arm.torque
    assert rig.episode()[-1]["is_last"] and rig.machine.phase is Phase.TORQUE_OFF
    assert rig.machine.health() == ("warn", "torque off (e-stop)")
    rig.tick(3)
    assert len(rig.arm.sent) == sent and len(rig.out.joint_states) >= 3  # nothing commanded
    for answer in (rig.resets.reset(), rig.resets.go_to_sleep()):
        message = answer.message if hasattr(answer, "message") else answer[1]
        assert "call torque_enable with data=true first" in message
    assert rig.log.said("error", "reset refused: torque is off (e-stop)")
    assert rig.machine.torque_enable() == (True, "torque on, holding")
    assert rig.arm.torque and rig.machine.phase is Phase.IDLE
    assert rig.resets.reset().success


def test_an_estop_stops_a_reset_motion_at_its_next_period():
    rig = Rig()
    rig.clock.on_sleep = lambda: (rig.machine.estop(), setattr(rig.clock, "on_sleep", None))
    answer = rig.resets.reset()
    assert not answer.success and answer.message == "moving to the reset pose: stopped (e-stop)"
    assert rig.machine.phase is Phase.TORQUE_OFF and not rig.arm.torque
    assert len(rig.arm.sent) == 1  # one period of the motion


@pytest.mark.parametrize("lookahead", [1, 2])
def test_teach_mode_records_what_the_hand_does_and_commands_nothing(lookahead):
    rig = Rig(mode="teach", teach_lookahead_steps=lookahead)
    assert rig.arm.torque_calls == [False]  # limp from the start
    assert rig.resets.reset().success
    assert rig.arm.torque_calls == [False, True, False]  # torque only for the reset motion
    sent = len(rig.arm.sent)
    rig.act(FAR)
    assert rig.machine.gate.counts["accepted"] == rig.machine.counts["stale_actions"] == 0
    positions = [RESET + [0.05 * t, 0.0, -0.03 * t] for t in range(STEPS + 1)]
    for position in positions[1:]:
        rig.arm.position = position.copy()  # a person moves the arm
        rig.tick()
    assert len(rig.arm.sent) == sent and rig.machine.phase is Phase.DONE
    episode = rig.episode()
    assert [step for _, step, _ in rig.out.demo_actions] == list(range(STEPS))
    for episode_id, step, target in rig.out.demo_actions:
        assert episode_id == episode[0]["episode_id"]
        later = episode[min(step + lookahead, STEPS)]["state"]
        np.testing.assert_allclose(target, later, atol=1e-6)


def test_an_overload_ends_the_episode_as_a_failure_and_the_next_reset_asks_for_a_reboot():
    rig = Rig(max_episode_steps=100)
    rig.resets.reset()
    rig.tick(2)
    rig.task.succeed = True  # what the task says does not make a failed episode a success
    rig.arm.faults = {3}
    rig.tick()
    last = rig.episode()[-1]
    assert last["is_last"] and not last["success"] and not last["is_terminal"]
    assert rig.log.said("error", "hardware error on c (ID 3): overload: its torque is off")
    assert "reboot_servo (servo_id 3)" in rig.log.said("error", "hardware error on")[0]
    assert rig.machine.health() == ("error", "overload") and rig.out.diagnostics >= 1
    measured = rig.arm.position.copy()
    rig.tick(3)
    np.testing.assert_allclose(rig.arm.sent[-1][:2], measured[:2])  # the others hold
    answer = rig.resets.reset()
    assert not answer.success and answer.message == (
        "hardware error on c (ID 3): overload: its torque is off; call reboot_servo "
        "(servo_id 3) first, or set reboot_on_reset:=true")
    assert rig.log.said("error", "reset refused: hardware error on c (ID 3)")
    rig.arm.recover(3)  # what the reboot_servo service does
    rig.tick()
    assert rig.log.said("info", "hardware error cleared: c (ID 3): overload")
    assert rig.resets.reset().success


def test_reboot_on_reset_reboots_the_failed_servo_itself():
    rig = Rig(reboot_on_reset=True)
    rig.arm.faults = {2}
    rig.tick()
    assert "which it does itself" in rig.log.said("error", "hardware error on b (ID 2)")[0]
    assert rig.resets.reset().success and rig.arm.faults == set()
    assert rig.log.said("warn", "reset: rebooting b (ID 2): overload (reboot_on_reset)")


def test_serial_errors_are_counted_and_too_many_in_a_row_fault():
    rig = Rig(max_episode_steps=100, max_consecutive_errors=3)
    rig.resets.reset()
    rig.arm.fail = [SerialFault("no status packet", servo_id=2)]
    rig.tick()
    assert rig.machine.counts["serial_errors"] == 1 and rig.machine.phase is Phase.RUNNING
    assert rig.log.said("error", "serial error (b (ID 2)): no status packet")
    assert rig.machine.health() == ("warn", "serial errors: no status packet")
    rig.tick()  # a good tick clears the run of errors
    assert rig.machine.health()[0] == "ok"
    rig.arm.fail = [SerialFault(f"timeout {i}") for i in range(3)]
    rig.tick(2)
    assert rig.machine.phase is Phase.RUNNING
    rig.tick()
    assert rig.machine.phase is Phase.FAULT and rig.episode()[-1]["is_last"]
    assert rig.log.said("error", "FAULT on /dev/fake: timeout 2")
    reads = rig.arm.reads
    rig.tick(3)
    assert rig.arm.reads == reads  # a fault commands nothing, reads nothing
    answer = rig.resets.reset()
    assert not answer.success and "fault state: timeout 2" in answer.message
    assert rig.machine.torque_enable()[0] is False
    assert rig.machine.health() == ("error", "timeout 2")


def test_a_lost_link_faults_at_once_and_still_asks_the_arm_to_hold():
    rig = Rig(max_episode_steps=100)
    rig.resets.reset()
    rig.tick()
    sent = len(rig.arm.sent)
    rig.arm.fail = [SerialFault("the port is lost", link_lost=True)]
    rig.tick()
    assert rig.machine.phase is Phase.FAULT and "lost" in rig.machine.fault_message
    assert rig.episode()[-1]["is_last"]
    np.testing.assert_allclose(rig.arm.sent[sent], rig.machine.last_reading.position)


@pytest.mark.parametrize("mode, blocked, torque_after", [
    ("sleep", False, False), ("sleep", True, True), ("hold", False, True),
    ("torque_off", False, False)])
def test_shutdown_ends_the_episode_then_applies_the_shutdown_mode(mode, blocked, torque_after):
    rig = Rig(max_episode_steps=100, shutdown_mode=mode)
    rig.resets.reset()
    rig.tick()
    if blocked:
        rig.arm.stuck = {1}
    rig.resets.shutdown()
    assert rig.episode()[-1]["is_last"] and rig.log.said("info", "episode 8 ended at step 2")
    assert rig.arm.torque is torque_after
    if mode == "sleep" and not blocked:
        np.testing.assert_allclose(rig.arm.position, SLEEP, atol=0.01)
    if blocked:
        assert rig.log.said("error", "shutdown: moving to the sleep pose: not reached within "
                            "1 s: b is")
        assert "torque stays ON" in rig.log.said("error", "shutdown:")[0]


def test_settings_check_their_modes_and_teach_is_the_mode():
    assert EpisodeSettings(mode="teach").teach and not EpisodeSettings().teach
    with pytest.raises(ValueError, match="mode must be one of"):
        EpisodeSettings(mode="learn")
    with pytest.raises(ValueError, match="shutdown_mode must be one of"):
        EpisodeSettings(shutdown_mode="off")


def test_the_machine_and_the_reset_sequence_import_no_ros_and_no_torch():
    code = ("import sys\n"
            "import myoe_robot_interface.hardware.episode_phases\n"
            "import myoe_robot_interface.hardware.reset_sequence\n"
            "print(sorted(m for m in ('rclpy', 'torch') if m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=60, check=True)
    assert done.stdout.strip() == "[]"
