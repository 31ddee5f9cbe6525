"""A small fast environment: a 2-D point mass that must reach a goal drawn anew every episode.

State [x, y, vx, vy, gx - x, gy - y] in the square [-1, 1]^2 with walls (the last two, the
offset to the goal as goal-conditioned tasks commonly give it, only with relative_goal);
action: an acceleration in [-1, 1]^2; goal [gx, gy] in the observation's "goal" (and,
optionally, drawn in a 64x64 top-view camera).
Dynamics per step: v <- damping v + accel a, p <- p + v (a wall stops the motion across it).
Success: |p - g| < goal_radius. Rewards: "sparse"/"success" 1 on success, else 0; "dense"
minus the distance. Episodes run max_episode_steps actions (truncation), or end at the first
success with is_terminal when terminate_on_success. Implements myoe_robot_interface.env_api
.SimEnv; the sim bridge serves it as robot "pointmass", task "reach" (pointmass_env.py), and
core tests and benchmarks drive it in-process. PointMassExpert is a PD controller.
"""

from __future__ import annotations

import numpy as np

from myoe_robot_interface.env_api import Obs
from myoe_robot_interface.spec import RobotSpec

TASKS = ("reach",)
REWARDS = ("sparse", "success", "dense")
CAMERA = "top"


class PointMassEnv:
    """The point mass reach task (see the module docstring)."""

    def __init__(self, task: str = "reach", seed: int | None = 0, max_episode_steps: int = 50,
                 cameras: tuple[str, ...] = (), image_size: int = 64, use_state: bool = True,
                 reward: str = "sparse", terminate_on_success: bool = False,
                 action_repeat: int = 1, goal_radius: float = 0.1, damping: float = 0.8,
                 accel: float = 0.05, relative_goal: bool = True) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown point mass task {task!r}; tasks: {list(TASKS)}")
        if reward not in REWARDS:
            raise ValueError(f"unknown reward {reward!r}; valid: {list(REWARDS)}")
        unknown = [c for c in cameras if c != CAMERA]
        if unknown:
            raise ValueError(f"the point mass has one camera, {CAMERA!r}; unknown {unknown}")
        if not use_state and not cameras:
            raise ValueError("use_state is false and no camera is named: nothing to observe")
        if max_episode_steps < 0 or action_repeat < 1 or image_size < 8:
            raise ValueError("need max_episode_steps >= 0 (0: default 50), action_repeat >= 1 "
                             "and image_size >= 8")
        self.max_steps = max_episode_steps or 50
        self.cameras, self.use_state = tuple(cameras), use_state
        self.reward_mode, self.terminate = reward, terminate_on_success
        self.action_repeat, self.radius = action_repeat, goal_radius
        self.damping, self.accel, self.size = damping, accel, image_size
        self.relative_goal = relative_goal
        names = ("x", "y", "vx", "vy") + (("dx", "dy") if relative_goal else ())
        self.spec = RobotSpec(
            robot="pointmass", task=task, state_dim=len(names) if use_state else 0, action_dim=2,
            action_low=(-1.0, -1.0), action_high=(1.0, 1.0), camera_names=self.cameras,
            image_height=image_size, image_width=image_size, goal_dim=2,
            goal_description="move the point mass into the goal disc",
            state_names=names if use_state else (),
            max_episode_steps=self.max_steps, joint_names=("x", "y"),
            joint_lower=(-1.0, -1.0), joint_upper=(1.0, 1.0))
        self._rng = np.random.default_rng(seed)
        grid = (np.arange(image_size) + 0.5) / image_size * 2.0 - 1.0
        self._px, self._py = np.meshgrid(grid, -grid)  # image row 0 is the top (y = +1)
        self.pos = np.zeros(2)
        self.vel = np.zeros(2)
        self.goal = np.zeros(2)
        self._steps, self._done = 0, True

    def reset(self, seed: int | None = None) -> Obs:
        if seed is not None:
            self._rng = np.random.default_rng(seed)
        self.goal = self._rng.uniform(-0.8, 0.8, 2)
        self.pos = self._rng.uniform(-0.9, 0.9, 2)
        while np.linalg.norm(self.pos - self.goal) < 0.4:
            self.pos = self._rng.uniform(-0.9, 0.9, 2)
        self.vel = np.zeros(2)
        self._steps, self._done = 0, False
        return self._obs(0.0, is_first=True, is_last=False, is_terminal=False)

    def step(self, action: np.ndarray) -> Obs:
        if self._done:
            raise RuntimeError("the episode is over (is_last was set): call reset() first")
        action = np.asarray(action, np.float64).reshape(-1)
        if action.shape != (2,) or not np.isfinite(action).all():
            raise ValueError(f"the point mass takes 2 finite values, got {action.tolist()}")
        action = np.clip(action, -1.0, 1.0)
        reward, success = 0.0, False
        for _ in range(self.action_repeat):
            self._move(action)
            success = success or self.distance() < self.radius
            reward += self._reward()
        self._steps += 1
        terminal = bool(self.terminate and success)
        self._done = terminal or self._steps >= self.max_steps
        return self._obs(reward, is_first=False, is_last=self._done, is_terminal=terminal,
                         success=success)

    def close(self) -> None:
        self._done = True

    def distance(self) -> float:
        return float(np.linalg.norm(self.pos - self.goal))

    def _move(self, action: np.ndarray) -> None:
        self.vel = self.damping * self.vel + self.accel * action
        pos = self.pos + self.vel
        hit = np.abs(pos) > 1.0
        self.vel[hit] = 0.0
        self.pos = np.clip(pos, -1.0, 1.0)

    def _reward(self) -> float:
        if self.reward_mode == "dense":
            return -self.distance()
        return float(self.distance() < self.radius)

    def _obs(self, reward: float, *, is_first: bool, is_last: bool, is_terminal: bool,
             success: bool | None = None) -> Obs:
        success = self.distance() < self.radius if success is None else success
        parts = [self.pos, self.vel] + ([self.goal - self.pos] if self.relative_goal else [])
        obs: Obs = {
            "state": np.concatenate(parts).astype(np.float32) if self.use_state else None,
            "images": {CAMERA: self.render()} if self.cameras else {},
            "goal": self.goal.astype(np.float32),
            "reward": float(reward), "success": bool(success), "is_first": is_first,
            "is_last": is_last, "is_terminal": is_terminal}
        return obs

    def render(self) -> np.ndarray:
        """Top view, upright: grey floor, green goal disc, red point mass (uint8 HxWx3)."""
        image = np.full((self.size, self.size, 3), 40, np.uint8)
        goal = (self._px - self.goal[0]) ** 2 + (self._py - self.goal[1]) ** 2 < self.radius ** 2
        image[goal] = (40, 200, 60)
        point = (self._px - self.pos[0]) ** 2 + (self._py - self.pos[1]) ** 2 < 0.06 ** 2
        image[point] = (230, 50, 40)
        return image


class PointMassExpert:
    """A PD controller toward the goal: a = clip(kp (g - p) - kd v), plus optional noise."""

    def __init__(self, task: str = "reach", kp: float = 4.0, kd: float = 12.0,
                 noise: float = 0.0, seed: int | None = None) -> None:
        if task not in TASKS:
            raise ValueError(f"unknown point mass task {task!r}; tasks: {list(TASKS)}")
        self.kp, self.kd, self.noise = kp, kd, noise
        self._rng = np.random.default_rng(seed)
        self._env: PointMassEnv | None = None

    def reset(self, env: PointMassEnv) -> None:
        self._env = env

    def act(self, obs: Obs) -> np.ndarray:
        if obs.get("state") is not None:
            pos, vel = obs["state"][:2], obs["state"][2:4]
        elif self._env is not None:  # pixels only: read the simulator (privileged state)
            pos, vel = self._env.pos, self._env.vel
        else:
            raise ValueError("the expert needs a state observation or reset(env) first")
        action = self.kp * (np.asarray(obs["goal"]) - pos) - self.kd * np.asarray(vel)
        if self.noise:
            action = action + self.noise * self._rng.normal(size=2)
        return np.clip(action, -1.0, 1.0).astype(np.float32)
