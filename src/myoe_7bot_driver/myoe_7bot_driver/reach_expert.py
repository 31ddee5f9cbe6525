"""The scripted 7Bot reach expert: absolute joint goals along a minimum-jerk path from where the
episode starts to the target, optionally with a seeded "shaking" oscillation on top (the paper's
demos are recorded "to encourage cascading errors"). ROS-free; it reads only the observation.

What it reads: the reach task's state (`reach_task.ReachTask`), the seven joint positions then
the six target angles (the goal vector, when present, is the same target). What it returns: the
driver's action, absolute position targets in radians for all seven joints (the effector holds
where it started), clipped to the spec's bounds (the joint limits). The driver clamps each
action's step to max_velocity / control_rate_hz (1 rad per step for the 7Bot's base, shoulder
and elbow at 1 Hz) and writes it when it arrives, so the observation of step t + 1 shows where
the action of step t took the arm, as in a lockstep simulation (`lag_steps` 0; more for a robot
whose observations show an action later).

The path: with N = `steps` actions per episode and the lag L, the action of step k is
start + (target - start) * s((k + 1) / (K + 1)) with K = N - 1 - L and s(x) = 10x^3 - 15x^4 +
6x^5 (minimum jerk, s(1) = 1); from k = K on it is the target, which the observation of step N
(the episode's last) shows.

Shaking: each arm joint j gets amplitude * sin(2 pi f k + phi_j) added to the action of step k
for k <= K - settle_steps, where f is in cycles per step (frequency_hz / control_rate_hz) and
phi_j is drawn uniformly in [0, 2 pi) per episode from the generator seeded with `seed`. The
last `settle_steps` observed actions are the clean path: settle_steps >= 1 and the demo ends on
the target (it recovers); 0 and it ends shaken, off the target by up to the amplitude on each
joint (a failure when that exceeds the task's tolerance, 5 degrees).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from myoe_robot_interface.env_api import Obs, SimEnv
from myoe_robot_interface.settings import setting


@dataclasses.dataclass(frozen=True)
class ReachExpertSettings:
    """The expert's settings (the reach expert node's parameters, one per field)."""

    steps: int = setting(0, "actions to reach the target in (0: the robot's max_episode_steps)",
                         low=0)
    shake_amplitude_rad: float = setting(0.0, "shaking: amplitude of the oscillation on each "
                                         "arm joint, rad (0: no shaking)", low=0.0)
    shake_frequency_hz: float = setting(0.4, "shaking: frequency in Hz at the robot's control "
                                        "rate (cycles per step where the robot is lockstep); "
                                        "at most half the control rate", low=0.0)
    settle_steps: int = setting(2, "shaking: the last observed actions without it (>= 1: the "
                                "demo ends on the target; 0: it ends shaken)", low=0)
    lag_steps: int = setting(0, "steps between an action and the observation that shows it, "
                             "minus one (0: the next observation shows it, as the drivers and "
                             "the sim bridge do)", low=0)

    def __post_init__(self) -> None:
        if not math.isfinite(self.shake_amplitude_rad) or self.shake_amplitude_rad < 0:
            raise ValueError(f"shake_amplitude_rad must be finite and >= 0, got "
                             f"{self.shake_amplitude_rad}")
        if not math.isfinite(self.shake_frequency_hz) or self.shake_frequency_hz < 0:
            raise ValueError(f"shake_frequency_hz must be finite and >= 0, got "
                             f"{self.shake_frequency_hz}")

    def cycles_per_step(self, control_rate_hz: float) -> float:
        """The shaking frequency in cycles per control step; ValueError above 0.5 (one sample
        per step cannot carry a faster oscillation: it would alias to a slower one)."""
        f = self.shake_frequency_hz / control_rate_hz if control_rate_hz > 0 else \
            self.shake_frequency_hz
        if self.shake_amplitude_rad > 0 and f > 0.5:
            raise ValueError(f"shake_frequency_hz {self.shake_frequency_hz:g} is {f:g} cycles "
                             f"per step at {control_rate_hz:g} Hz; at most 0.5 (half the "
                             f"control rate) can be sampled")
        return f


def minimum_jerk(x: float) -> float:
    """s(x) = 10x^3 - 15x^4 + 6x^5 on [0, 1], clipped outside: 0 -> 0, 1 -> 1, with zero
    velocity and acceleration at both ends."""
    x = min(max(x, 0.0), 1.0)
    return x ** 3 * (10.0 - 15.0 * x + 6.0 * x * x)


class ReachExpert:
    """`reset(env)` reads env.spec (bounds, target size, control rate, episode length); each
    `act(obs)` returns the next step's action; an `is_first` observation starts a new path from
    that observation's joints to its target."""

    def __init__(self, settings: ReachExpertSettings | None = None, seed: int = 0) -> None:
        self.settings = settings or ReachExpertSettings()
        self.rng = np.random.default_rng(seed)
        self.spec = None
        self.start = self.goal = self.phases = None
        self.k = 0

    def reset(self, env: SimEnv) -> None:
        spec = env.spec
        if spec.goal_dim <= 0 or spec.state_dim != spec.action_dim + spec.goal_dim:
            raise ValueError(f"{spec.robot}/{spec.task} is no reach task: the state must be "
                             f"the {spec.action_dim} joint positions then the target "
                             f"(state_dim {spec.state_dim}, goal_dim {spec.goal_dim})")
        s = self.settings
        self.spec = spec
        self.steps = s.steps or spec.max_episode_steps
        self.lag = s.lag_steps
        self.arrive = max(self.steps - 1 - self.lag, 0)  # K: the first action at the target
        self.cycles = s.cycles_per_step(spec.control_rate_hz)
        self.low = np.asarray(spec.action_low, np.float64)
        self.high = np.asarray(spec.action_high, np.float64)

    def begin(self, obs: Obs) -> None:
        """A new episode from this (first) observation: the path's ends and the shaking's
        phases."""
        spec = self.spec
        state = np.asarray(obs["state"], np.float64)
        target = np.asarray(obs["goal"] if obs.get("goal") is not None
                            else state[spec.action_dim:], np.float64)
        self.start = state[:spec.action_dim].copy()
        self.goal = self.start.copy()
        self.goal[:spec.goal_dim] = target
        self.phases = self.rng.uniform(0.0, 2.0 * np.pi, spec.goal_dim)
        self.k = 0

    def path(self, k: int) -> np.ndarray:
        """The clean action of step k (no shaking)."""
        return self.start + (self.goal - self.start) * minimum_jerk((k + 1) / (self.arrive + 1))

    def shaking(self, k: int) -> np.ndarray:
        """The oscillation added to the action of step k (zeros where it settles)."""
        offset = np.zeros(self.spec.action_dim)
        s = self.settings
        if s.shake_amplitude_rad > 0 and k <= self.arrive - s.settle_steps:
            offset[:self.spec.goal_dim] = s.shake_amplitude_rad * np.sin(
                2.0 * np.pi * self.cycles * k + self.phases)
        return offset

    def act(self, obs: Obs) -> np.ndarray:
        if self.spec is None:
            raise RuntimeError("call reset(env) before act")
        if obs.get("is_first") or self.start is None:
            self.begin(obs)
        action = np.clip(self.path(self.k) + self.shaking(self.k), self.low, self.high)
        self.k += 1
        return action.astype(np.float32)
