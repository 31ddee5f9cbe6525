"""What every simulator of the bridge shares: episodes, action repeat, rewards, observations.

A subclass wraps one simulator and implements the hooks (`_sim_reset`, `_sim_step`, `_state`,
`_render_scene`, `_joint_state`); this class turns them into the `SimEnv` contract of
`myoe_robot_interface.env_api`: step counting and truncation, the sparse reward, images from the
cheap renderer, and the RobotSpec.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from myoe_robot_interface.env_api import Obs
from myoe_robot_interface.spec import RobotSpec
from myoe_sim_bridge.envs.options import EnvOptions
from myoe_sim_bridge.envs.rendering import CameraRenderer, FreeCamera, model_camera_names

JointState = tuple[tuple[str, ...], np.ndarray, np.ndarray]


class BridgeEnv:
    """Base of the bridge's simulators; subclasses set the class attributes and the hooks."""

    robot: str = ""
    default_sim_steps: int = 500         # simulator steps per episode by default
    free_cameras: Mapping[str, FreeCamera] = {}

    def __init__(self, task: str, options: EnvOptions) -> None:
        self.task = task
        self.options = options
        self.max_episode_steps = options.episode_steps(
            max(1, self.default_sim_steps // options.action_repeat))
        self._renderer: CameraRenderer | None = None
        self._rendered_model: mujoco.MjModel | None = None
        self._steps = 0
        self._done = True
        self.spec: RobotSpec | None = None

    # --- hooks for subclasses -----------------------------------------------------------------

    def _sim_reset(self, seed: int | None) -> None:
        """Start a simulator episode (a new goal); `seed` re-seeds its randomness."""
        raise NotImplementedError

    def _sim_step(self, action: np.ndarray) -> tuple[float, bool]:
        """One simulator step: (the simulator's own reward, the task's success now)."""
        raise NotImplementedError

    def _state(self) -> np.ndarray:
        raise NotImplementedError

    def _render_scene(self) -> tuple[mujoco.MjModel, mujoco.MjData]:
        """The MjModel and MjData that cameras render."""
        raise NotImplementedError

    def _joint_state(self) -> JointState:
        """Arm joint names, positions and velocities."""
        raise NotImplementedError

    def _sparse_reward(self, success: bool) -> float:
        """The paper's sparse reward of one simulator step."""
        return float(success)

    # --- spec ---------------------------------------------------------------------------------

    def _make_spec(self, *, action_low: np.ndarray, action_high: np.ndarray,
                   state_names: tuple[str, ...], goal_description: str,
                   joint_limits: tuple[np.ndarray, np.ndarray]) -> RobotSpec:
        """The spec of this env; call after a first `_sim_reset` so the state has its size."""
        self._check_cameras()
        state_dim = len(self._state()) if self.options.use_state else 0
        joint_names = self._joint_state()[0]
        size = self.options.image_size
        return RobotSpec(
            robot=self.robot, task=self.task, state_dim=state_dim,
            action_dim=len(action_low),
            action_low=tuple(float(v) for v in action_low),
            action_high=tuple(float(v) for v in action_high),
            camera_names=self.options.cameras, image_height=size, image_width=size,
            goal_description=goal_description,
            state_names=tuple(state_names) if self.options.use_state else (),
            control_rate_hz=0.0, max_episode_steps=self.max_episode_steps,
            joint_names=tuple(joint_names),
            joint_lower=tuple(float(v) for v in joint_limits[0]),
            joint_upper=tuple(float(v) for v in joint_limits[1]))

    def _check_cameras(self) -> None:
        model = self._render_scene()[0]
        known = model_camera_names(model) + sorted(self.free_cameras)
        unknown = [name for name in self.options.cameras if name not in known]
        if unknown:
            raise ValueError(f"{self.robot} has no camera(s) {unknown}; valid: {known}")

    # --- SimEnv -------------------------------------------------------------------------------

    def reset(self, seed: int | None = None) -> Obs:
        """Start an episode with a new goal; `seed` None continues the random stream."""
        self._sim_reset(seed)
        self._steps = 0
        self._done = False
        return self._observation(reward=0.0, success=False, is_first=True, is_last=False,
                                 is_terminal=False)

    def step(self, action: np.ndarray) -> Obs:
        """Apply one action `action_repeat` times: reward summed, success if at any repeat."""
        if self._done:
            raise RuntimeError("step after the episode's last observation: call reset first")
        action = self._checked_action(action)
        reward, success = 0.0, False
        for _ in range(self.options.action_repeat):
            dense, now = self._sim_step(action)
            reward += dense if self.options.reward == "dense" else (
                self._sparse_reward(now) if self.options.reward == "sparse" else float(now))
            success = success or now
            if now and self.options.terminate_on_success:
                break
        self._steps += 1
        terminal = bool(success and self.options.terminate_on_success)
        self._done = terminal or self._steps >= self.max_episode_steps
        return self._observation(reward=reward, success=success, is_first=False,
                                 is_last=self._done, is_terminal=terminal)

    def close(self) -> None:
        """Release the renderer; subclasses also close their simulator."""
        self._close_renderer()

    def _close_renderer(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def joint_state(self) -> JointState:
        """Arm joint names, positions and velocities now (for sensor_msgs/JointState)."""
        return self._joint_state()

    @property
    def steps(self) -> int:
        """Actions taken in the current episode."""
        return self._steps

    # --- helpers ------------------------------------------------------------------------------

    def _checked_action(self, action: np.ndarray) -> np.ndarray:
        spec = self.spec
        action = np.asarray(action, np.float64).ravel()
        if action.shape != (spec.action_dim,):
            raise ValueError(f"{self.robot}/{self.task} takes {spec.action_dim} action values, "
                             f"got {action.size}")
        if not np.isfinite(action).all():
            raise ValueError(f"action has non-finite values: {action.tolist()}")
        return np.clip(action, spec.action_low, spec.action_high)

    def _observation(self, **flags: Any) -> Obs:
        obs: Obs = dict(flags)
        obs["state"] = self._state().astype(np.float32) if self.options.use_state else None
        obs["images"] = self.render() if self.options.cameras else {}
        obs["goal"] = None
        return obs

    def render(self) -> dict[str, np.ndarray]:
        """Upright frames of the configured cameras (builds the renderer on first use)."""
        model, data = self._render_scene()
        if self._renderer is None or self._rendered_model is not model:
            self._close_renderer()  # the simulator rebuilt its model: settings and context are new
            size = self.options.image_size
            self._renderer = CameraRenderer(model, data, self.options.cameras, size, size,
                                            self.free_cameras)
            self._rendered_model = model
        return self._renderer.render()
