"""Meta-World 3.x (`*-v3` tasks, Sawyer arm) as a bridge env, with a new goal at every reset.

Meta-World's MT1 benchmark draws each reset's goal from a fixed list of 50 variations; the paper
re-draws the goal from the task's own distribution at every reset. The env here is built the
way MT1 builds its tasks (task kwargs set, task marked as set) but with the random vector left
unfrozen and drawn from the env's seeded `np_random`, so every reset places a fresh goal and a
seed reproduces the sequence. The goal position is part of the 39-d state (MT1's setting)
unless `goal_observable` is false, in which case those three entries are zero.
"""

from __future__ import annotations

import numpy as np

from myoe_sim_bridge.envs.base import BridgeEnv, JointState
from myoe_sim_bridge.envs.joints import ModelJoints, joints_with_prefix
from myoe_sim_bridge.envs.options import EnvOptions

MAX_PATH_LENGTH = 500  # Meta-World's own episode length, in simulator steps
_PART_NAMES = ("hand_x", "hand_y", "hand_z", "gripper") + tuple(
    f"object_{i}" for i in range(14))
STATE_NAMES = _PART_NAMES + tuple(f"prev_{n}" for n in _PART_NAMES) + (
    "goal_x", "goal_y", "goal_z")


def metaworld_tasks() -> list[str]:
    from metaworld.env_dict import ALL_V3_ENVIRONMENTS
    return sorted(ALL_V3_ENVIRONMENTS)


class MetaWorldEnv(BridgeEnv):
    """One Meta-World v3 task; goal re-drawn at every reset; rewards as EnvOptions says."""

    robot = "metaworld"
    default_sim_steps = MAX_PATH_LENGTH

    def __init__(self, task: str, options: EnvOptions, goal_observable: bool = True) -> None:
        from metaworld.env_dict import ALL_V3_ENVIRONMENTS, ML1_ARGS_KWARGS
        super().__init__(task, options)
        env = ALL_V3_ENVIRONMENTS[task]()
        kwargs = dict(ML1_ARGS_KWARGS[task]["kwargs"])
        kwargs.pop("task_id", None)
        env._set_task_called = True
        env._set_task_inner(**kwargs)
        env._freeze_rand_vec = False   # draw a new goal at every reset ...
        env.seeded_rand_vec = True     # ... from env.np_random, so a seed reproduces it
        if env._partially_observable == goal_observable:
            env._partially_observable = not goal_observable
            env.__dict__.pop("sawyer_observation_space", None)  # a cached_property
        env.max_path_length = self.max_episode_steps * options.action_repeat
        env.seed(int(options.seed))
        self.env = env
        self._joints = ModelJoints(env.model, joints_with_prefix(env.model, ("right_j",)))
        self._obs = env.reset()[0]
        low, high = env.action_space.low, env.action_space.high
        self.spec = self._make_spec(
            action_low=low, action_high=high, state_names=STATE_NAMES,
            goal_description=task.removesuffix("-v3").replace("-", " "),
            joint_limits=(self._joints.lower, self._joints.upper))

    def _sim_reset(self, seed: int | None) -> None:
        if seed is not None:
            self.env.seed(int(seed))
        self._obs = self.env.reset()[0]

    def _sim_step(self, action: np.ndarray) -> tuple[float, bool]:
        self._obs, reward, _, _, info = self.env.step(action.astype(np.float32))
        return float(reward), bool(info["success"])

    def _sparse_reward(self, success: bool) -> float:
        return float(success) - 1.0  # the reference's Meta-World reward

    def _state(self) -> np.ndarray:
        return np.asarray(self._obs, np.float32)

    def _render_scene(self):
        return self.env.model, self.env.data

    def _joint_state(self) -> JointState:
        return self._joints.read(self.env.data)

    @property
    def goal_position(self) -> np.ndarray:
        """Where the task's goal is this episode (for tests and tools)."""
        return np.asarray(self.env._target_pos, np.float64).copy()

    def close(self) -> None:
        super().close()
        self.env.close()
