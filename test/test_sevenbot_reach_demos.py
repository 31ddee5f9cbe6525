"""The 7Bot reach expert and its shaking demos (issue 31, "7Bot reach on the driver").

Without ROS: the expert (myoe_7bot_driver.reach_expert) drives the driver's own episode machine,
reach task and safety layer, built from config/sevenbot.yaml, on a fake arm that goes to each
command rounded to whole degrees (the 7Bot's resolution), at the paper's 1 Hz and 10 steps. The
targets are the reach task's own draws (target_noise_rad 1.0 around the shipped target,
clipped to the joint limits; reset seeds 0..19). Checked: it reaches them without shaking; the
shaking is in its actions (the spectrum of the difference to the clean path: its peak at the
set frequency, its height the set amplitude) and in the arm's motion; settle_steps decides
whether a shaken demo ends on the target.

Over DDS: record_demos --robot sevenbot starts the real sevenbot_driver on its emulated
controller (a pseudo-terminal), record_demo and sevenbot_reach_expert as processes, records
5 shaking 10-step demos and converts them with bag_to_episodes; a listener in this process
keeps what the expert and the driver published, and the episode files must hold exactly that.
"""

from __future__ import annotations

import os
import threading
import types

import numpy as np
import pytest
from myoe_msgs.msg import Action, Observation
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from myoe_7bot_driver.reach_expert import ReachExpert, ReachExpertSettings, minimum_jerk
from myoe_7bot_driver.reach_task import ReachTask
from myoe_robot_interface.hardware import robot_config
from myoe_robot_interface.hardware.backend import JointReading, RobotBackend
from myoe_robot_interface.hardware.episode_phases import EpisodeMachine, EpisodeSettings
from myoe_robot_interface.hardware.reset_sequence import ResetSequence
from myoe_robot_interface.hardware.safety import ActionGate, SafetyLimiter

CONFIG = robot_config.load_robot_config(
    robot_config.default_config_path("myoe_7bot_driver", "sevenbot.yaml"))
LIMITS = CONFIG["limits"]
TARGET = [0.4, 0.5, 0.3, 0.0, -0.3, 0.0]  # config/sevenbot_reach.yaml's
TOLERANCE = np.radians(5.0)
RATE, STEPS = 1.0, 10  # the paper's
SHAKE = {"shake_amplitude_rad": 0.15, "shake_frequency_hz": 0.4}  # record_demos' defaults


class WholeDegreeArm(RobotBackend):
    """Joints go to each command at once, rounded to whole degrees."""

    def __init__(self) -> None:
        self.limits, self.port, self.stats = LIMITS, "fake", {}
        self.position = np.zeros(LIMITS.size)

    def read(self) -> JointReading:
        zeros = np.zeros(LIMITS.size)
        return JointReading(self.position.copy(), zeros, zeros, stamp=0.0)

    def write(self, targets) -> None:
        self.position = np.radians(np.round(np.degrees(np.asarray(targets, np.float64))))

    def set_torque(self, enabled) -> None:
        pass

    def close(self) -> None:
        pass


class Kept:
    """The machine's outputs and log, kept."""

    def __init__(self) -> None:
        self.observations: list[dict] = []

    def publish_observation(self, obs, episode_id, step):
        self.observations.append(dict(obs, episode_id=episode_id, step=step))
        return self.observations[-1]

    def publish_joint_state(self, reading) -> None:
        pass

    def publish_demo_action(self, target, episode_id, step) -> None:
        pass

    def publish_diagnostics(self) -> None:
        pass

    def info(self, text, **_) -> None:
        pass

    warn = error = info


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.t += seconds


class Driver:
    """sevenbot_driver's episode machine and reset sequence around the fake arm, for demos
    (end_on_success false: every episode has its `steps`)."""

    def __init__(self, steps: int = STEPS, noise: float = 1.0) -> None:
        self.task = ReachTask(LIMITS, TARGET, TOLERANCE, target_noise_rad=noise)
        self.kept, self.clock = Kept(), Clock()
        gate = ActionGate(SafetyLimiter(LIMITS, 1.0 / RATE), 1.5 / RATE)
        self.machine = EpisodeMachine(
            WholeDegreeArm(), self.task, gate,
            EpisodeSettings(max_episode_steps=steps, end_on_success=False), self.kept,
            self.kept, self.clock, episode_id=0)
        self.resets = ResetSequence(self.machine, robot_config.pose(CONFIG, "reset"),
                                    lambda: robot_config.pose(CONFIG, "sleep"))
        params = types.SimpleNamespace(image_height=64, image_width=64, control_rate_hz=RATE,
                                       episode=types.SimpleNamespace(max_episode_steps=steps))
        self.env = types.SimpleNamespace(spec=robot_config.make_spec("7bot", self.task, LIMITS,
                                                                     params))

    def episode(self, expert: ReachExpert, seed: int) -> tuple[list[dict], np.ndarray]:
        """One episode driven by `expert` from reset(seed): its observations and actions."""
        m = self.machine
        obs = self.resets.reset(seed).observation
        observations, actions = [obs], []
        while not obs["is_last"]:
            action = expert.act(obs)
            actions.append(action)
            m.on_action(m.episode_id, m.step, lambda a=action: a)
            self.clock.t += 1.0 / RATE
            m.on_control_tick()
            obs = self.kept.observations[-1]
            observations.append(obs)
        return observations, np.array(actions)


def expert(driver: Driver, seed: int = 0, **settings) -> ReachExpert:
    e = ReachExpert(ReachExpertSettings(**settings), seed)
    e.reset(driver.env)
    return e


def final_error(observations: list[dict]) -> float:
    state = observations[-1]["state"]
    return float(np.abs(state[:6] - state[7:]).max())


def first_success(observations: list[dict]) -> int | None:
    return next((o["step"] for o in observations if o["success"]), None)


def test_the_expert_reaches_seeded_targets_in_ten_steps_without_shaking():
    driver = Driver()
    clean = expert(driver)
    reached, targets = 0, []
    for seed in range(20):
        observations, actions = driver.episode(clean, seed)
        targets.append(observations[0]["goal"])
        assert [o["step"] for o in observations] == list(range(STEPS + 1))
        np.testing.assert_allclose(actions[-1, :6], observations[0]["goal"], atol=1e-6)
        assert not np.allclose(actions[-2, :6], observations[0]["goal"], atol=1e-6)
        reached += observations[-1]["success"] and final_error(observations) <= TOLERANCE
    assert reached >= 19, f"{reached} of 20 targets reached"
    spread = np.ptp(np.array(targets), axis=0)
    assert (spread[:3] > 1.0).all()  # the targets differ: drawn, not the one fixed target


def fit(residual: np.ndarray, cycles: float) -> np.ndarray:
    """Per column: the amplitude of the least-squares sinusoid at `cycles` per step."""
    k = np.arange(len(residual))
    basis = np.stack([np.sin(2 * np.pi * cycles * k), np.cos(2 * np.pi * cycles * k)], 1)
    coef, *_ = np.linalg.lstsq(basis, residual, rcond=None)
    return np.hypot(coef[0], coef[1])


def test_shaking_is_in_the_actions_at_its_amplitude_and_frequency():
    """A long episode (64 steps at 0.25 cycles per step, nothing settles): over its first 48
    actions (12 whole cycles), the spectrum of the actions minus the clean path's peaks at bin
    12 (= 0.25 * 48) on every arm joint, with the amplitude as its height."""
    driver = Driver(steps=64, noise=0.0)
    amplitude, cycles = 0.12, 0.25
    _, clean = driver.episode(expert(driver), seed=0)
    _, shaken = driver.episode(expert(driver, seed=5, shake_amplitude_rad=amplitude,
                                      shake_frequency_hz=cycles, settle_steps=0), seed=0)
    residual = (shaken - clean)[:48, :6]
    spectrum = np.abs(np.fft.rfft(residual, axis=0)) * 2 / len(residual)
    assert (spectrum.argmax(axis=0) == 12).all()
    np.testing.assert_allclose(spectrum[12], amplitude, rtol=1e-3)
    np.testing.assert_allclose(fit(residual, cycles), amplitude, rtol=1e-3)
    np.testing.assert_allclose((shaken - clean)[:, 6], 0.0)  # the effector does not shake


def test_the_ten_step_demos_shake_then_settle_on_the_target():
    """The demos' setting: 0.15 rad at 0.4 Hz (1 Hz control), the last 2 observed actions still.
    The actions of steps 0..7 carry the oscillation, 8..9 are the clean path; the arm shows it
    in the next observation (the driver writes an action when it arrives), to the degree."""
    driver = Driver(noise=0.0)
    observations, clean = driver.episode(expert(driver), seed=1)
    clean_states = np.array([o["state"][:6] for o in observations])
    observations, shaken = driver.episode(expert(driver, seed=3, **SHAKE), seed=1)
    residual = (shaken - clean)[:, :6]
    np.testing.assert_allclose(fit(residual[:8], 0.4), 0.15, rtol=1e-3)
    np.testing.assert_allclose(residual[8:], 0.0, atol=1e-6)
    moved = np.array([o["state"][:6] for o in observations]) - clean_states
    np.testing.assert_allclose(moved[1:9], residual[:8], atol=np.radians(1.0))
    np.testing.assert_allclose(moved[9:], 0.0, atol=np.radians(1.0))
    assert first_success(observations) == 9 and observations[-1]["success"]


def test_settle_steps_decide_whether_a_shaken_demo_recovers():
    driver = Driver()
    recovers = expert(driver, seed=0, settle_steps=2, **SHAKE)
    ends_shaken = expert(driver, seed=0, settle_steps=0, **SHAKE)
    recovered = [driver.episode(recovers, seed) for seed in range(20)]
    failed = [driver.episode(ends_shaken, seed) for seed in range(20)]
    # shaken until it settles: no success before step 9, then on the target
    assert sum(first_success(o) == 9 and o[-1]["success"] for o, _ in recovered) >= 19
    # still shaking at the end: off the target by more than the tolerance
    assert sum(not o[-1]["success"] and final_error(o) > TOLERANCE for o, _ in failed) >= 19


def test_a_shaking_frequency_above_half_the_control_rate_is_refused():
    settings = ReachExpertSettings(shake_amplitude_rad=0.1, shake_frequency_hz=0.6)
    with pytest.raises(ValueError, match="at most 0.5"):
        settings.cycles_per_step(RATE)
    assert settings.cycles_per_step(2.0) == pytest.approx(0.3)
    with pytest.raises(ValueError, match="shake_amplitude_rad"):
        ReachExpertSettings(shake_amplitude_rad=float("nan"))
    assert minimum_jerk(0.0) == 0.0 and minimum_jerk(1.0) == 1.0 and minimum_jerk(0.5) == 0.5


# --- over DDS: the driver on its emulator, the recorder, the expert; then the converter -----

QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE)
DEMO_RATE = 5.0  # faster than the arm's 1 Hz, as the emulator allows; 0.4 cycles per step
DEMO_SHAKE_HZ, DEMO_AMPLITUDE = 0.4 * DEMO_RATE, 0.1


def test_five_shaking_demos_through_the_driver_are_recorded_and_converted(ros, tmp_path,
                                                                           monkeypatch):
    from myoe_agent.core.data.episode_io import load_episode
    from myoe_agent.core.replay.demos import load_demo
    from myoe_agent.tools import record_demos
    from myoe_robot_interface.spec import RobotSpec

    started = []  # every process record_demos starts
    start = record_demos.ros_process
    monkeypatch.setattr(record_demos, "ros_process",
                        lambda *a, **k: started.append(start(*a, **k)) or started[-1])
    namespace = f"/record_demos_{os.getpid()}"
    listener = ros.node("listener")
    raw = {"observation": [], "action": []}
    for role, kind in (("observation", Observation), ("action", Action)):
        listener.create_subscription(kind, f"{namespace}/{role}", raw[role].append, QOS,
                                     raw=True)
    demos = tmp_path / "demos"
    args = ["--robot", "sevenbot", "--episodes", "5", "--seed", "4", "--rate", str(DEMO_RATE),
            "--shake-hz", str(DEMO_SHAKE_HZ), "--shake-amplitude", str(DEMO_AMPLITUDE),
            "--out", str(tmp_path / "bag"), "--convert-to", str(demos), "--timeout", "240"]
    result = {}
    worker = threading.Thread(target=lambda: result.update(rc=record_demos.main(args)))
    worker.start()
    ros.spin_until(lambda: not worker.is_alive(), 300, "record_demos to finish")
    assert result["rc"] == 0
    assert [p.args[3:5] for p in started] == [
        ["myoe_7bot_driver", "sevenbot_driver"], ["myoe_agent", "record_demo"],
        ["myoe_7bot_driver", "sevenbot_reach_expert"]]
    assert all(p.poll() is not None for p in started)  # every process it started has ended

    seen = {role: [deserialize_message(data, kind) for data in raw[role]]
            for role, kind in (("observation", Observation), ("action", Action))}
    files = sorted(demos.glob("*.safetensors"))
    assert len(files) == 5
    for path in files:
        episode, meta = load_episode(path)
        spec = RobotSpec.from_dict(meta["spec"])
        assert (meta["robot"], meta["task"], spec.robot, spec.task) == ("7bot", "reach") * 2
        assert (spec.control_rate_hz, spec.max_episode_steps, spec.action_dim) == (
            DEMO_RATE, STEPS, 7)
        assert meta["steps"] == STEPS and meta["is_expert"] and meta["success"]
        load_demo(path, spec)  # what the replay server loads
        published = {m.step: np.asarray(m.values, np.float32) for m in seen["action"]
                     if m.episode_id == meta["episode_id"]}
        observed = [m for m in seen["observation"] if m.episode_id == meta["episode_id"]]
        assert sorted(published) == list(range(STEPS)) and len(observed) == STEPS + 1
        np.testing.assert_array_equal(episode["action"][:STEPS],
                                      np.stack([published[k] for k in range(STEPS)]))
        np.testing.assert_array_equal(episode["state"],
                                      np.stack([np.asarray(m.state, np.float32)
                                                for m in observed]))
        target = episode["state"][0, 7:]
        np.testing.assert_allclose(target, TARGET, atol=1e-6)  # the task file's fixed target
        # the shaking, at its frequency and amplitude, on the actions before they settle
        path = episode["state"][0, :6] + (target - episode["state"][0, :6]) * np.array(
            [[minimum_jerk((k + 1) / 10)] for k in range(8)])
        np.testing.assert_allclose(fit(episode["action"][:8, :6] - path, 0.4), DEMO_AMPLITUDE,
                                   rtol=1e-3)
        assert episode["success"][-1] and not episode["is_terminal"].any()
