"""Franka Kitchen (gymnasium-robotics FrankaKitchen-v1) single-task bridge envs.

The paper makes Kitchen harder with noise on the robot's actions: gymnasium-robotics adds
uniform noise (scaled by robot_noise_ratio) to the joint readings from which each velocity
action is integrated into a position target, so the noise reaches the commands, and noise
(object_noise_ratio) to the object readings. `action_noise` switches the reference's ratios
(0.01 and 5e-4) on or off. Success is the task's joint configuration within gymnasium-robotics'
threshold of its goal, recomputed every step (not latched); episodes are 280 steps.
"""

from __future__ import annotations

import numpy as np

from myoe_sim_bridge.envs.base import BridgeEnv, JointState
from myoe_sim_bridge.envs.joints import ModelJoints, joints_with_prefix
from myoe_sim_bridge.envs.options import EnvOptions
from myoe_sim_bridge.envs.rendering import FreeCamera

EPISODE_STEPS = 280
ROBOT_NOISE_RATIO = 0.01     # the reference's ratios
OBJECT_NOISE_RATIO = 5e-4
# bridge task name -> (gymnasium-robotics element, language goal)
TASKS = {
    "kettle": ("kettle", "move the kettle to the top left burner"),
    "light_switch": ("light switch", "turn on the light switch"),
    "microwave": ("microwave", "open the microwave door"),
    "slide_cabinet": ("slide cabinet", "open the slide cabinet"),
}
# gymnasium-robotics' viewer pose, under the name "default"
FREE_CAMERAS = {"default": FreeCamera(lookat=(-0.2, 0.5, 2.0), distance=2.2, azimuth=70.0,
                                      elevation=-35.0)}
STATE_NAMES = tuple(f"robot_qpos_{i}" for i in range(9)) + tuple(
    f"robot_qvel_{i}" for i in range(9)) + tuple(f"object_qpos_{i}" for i in range(21)) + tuple(
    f"object_qvel_{i}" for i in range(20))


def kitchen_tasks() -> list[str]:
    return sorted(TASKS)


def canonical_task(task: str) -> str:
    """Accept gymnasium-robotics' spelling ("light switch") for the bridge's ("light_switch")."""
    return task.strip().replace(" ", "_")


class KitchenEnv(BridgeEnv):
    """One Franka Kitchen task; 9-d joint-velocity actions; 59-d state."""

    robot = "kitchen"
    default_sim_steps = EPISODE_STEPS
    free_cameras = FREE_CAMERAS

    def __init__(self, task: str, options: EnvOptions) -> None:
        from gymnasium_robotics.envs.franka_kitchen.kitchen_env import KitchenEnv as Kitchen
        super().__init__(task, options)
        self.element, goal_description = TASKS[task]
        noise = options.action_noise
        self.env = Kitchen(tasks_to_complete=[self.element], terminate_on_tasks_completed=False,
                           remove_task_when_completed=False,
                           robot_noise_ratio=ROBOT_NOISE_RATIO if noise else 0.0,
                           object_noise_ratio=OBJECT_NOISE_RATIO if noise else 0.0)
        self._obs = self.env.reset(seed=int(options.seed))[0]
        self._joints = ModelJoints(self.env.model, joints_with_prefix(self.env.model, ("robot:",)))
        space = self.env.action_space
        self.spec = self._make_spec(
            action_low=space.low, action_high=space.high, state_names=STATE_NAMES,
            goal_description=goal_description,
            joint_limits=(self._joints.lower, self._joints.upper))

    def goal_distance(self) -> float:
        """Distance of the task's joints from their goal (success below the threshold)."""
        achieved = self._obs["achieved_goal"][self.element]
        return float(np.linalg.norm(achieved - self._obs["desired_goal"][self.element]))

    def _sim_reset(self, seed: int | None) -> None:
        self._obs = self.env.reset(seed=None if seed is None else int(seed))[0]

    def _sim_step(self, action: np.ndarray) -> tuple[float, bool]:
        from gymnasium_robotics.envs.franka_kitchen.kitchen_env import BONUS_THRESH
        self._obs, reward, _, _, _ = self.env.step(action)
        return float(reward), self.goal_distance() < BONUS_THRESH

    def _state(self) -> np.ndarray:
        return np.asarray(self._obs["observation"], np.float32)

    def _render_scene(self):
        return self.env.model, self.env.data

    def _joint_state(self) -> JointState:
        return self._joints.read(self.env.data)

    def close(self) -> None:
        super().close()
        self.env.close()
