"""robosuite 1.5 Lift and Door with a Panda arm as bridge envs (sparse reward, horizon 1000).

robosuite's placement sampler draws the cube's / door's pose at every reset (the paper's goal
change per episode) from the env's own generator, which a reset seed re-seeds in place. The
bridge renders robosuite's cameras itself with the cheap settings (robosuite's camera
observables stay off), and rebuilds the renderer whenever robosuite rebuilds its MjModel (it
does on every reset when `hard_reset` is true). The state is robosuite's "object-state" followed
by "robot0_proprio-state", as its GymWrapper orders them; `spec.state_names` names every entry.
"""

from __future__ import annotations

import numpy as np

from myoe_sim_bridge.envs.base import BridgeEnv, JointState
from myoe_sim_bridge.envs.joints import ModelJoints, joints_with_prefix
from myoe_sim_bridge.envs.options import EnvOptions

HORIZON = 1000  # the paper's robosuite episode length
TASKS = {
    "Lift": "lift the cube",
    "Door": "open the door",
}
STATE_MODALITIES = ("object", "robot0_proprio")


def robosuite_tasks() -> list[str]:
    return sorted(TASKS)


class RobosuiteEnv(BridgeEnv):
    """robosuite `task` with robots="Panda", reward_shaping off unless reward is "dense"."""

    robot = "robosuite"
    default_sim_steps = HORIZON

    def __init__(self, task: str, options: EnvOptions, control_freq: int = 20,
                 hard_reset: bool = False) -> None:
        import robosuite
        super().__init__(task, options)
        if control_freq <= 0:
            raise ValueError(f"control_freq must be positive, got {control_freq}")
        self.env = robosuite.make(
            task, robots="Panda", reward_shaping=options.reward == "dense",
            use_camera_obs=False, has_renderer=False, has_offscreen_renderer=False,
            control_freq=int(control_freq), horizon=self.max_episode_steps * options.action_repeat,
            ignore_done=True, hard_reset=bool(hard_reset), seed=int(options.seed))
        self._obs = self.env.reset()
        self._state_keys = self._state_observables()
        model = self.env.sim.model._model
        self._joint_names = joints_with_prefix(model, ("robot0_joint", "gripper0_"))
        self._joints = ModelJoints(model, self._joint_names)
        self._joints_model = model
        low, high = self.env.action_spec
        self.spec = self._make_spec(
            action_low=low, action_high=high, state_names=self._state_names(),
            goal_description=TASKS[task], joint_limits=(self._joints.lower, self._joints.upper))

    def _state_observables(self) -> list[str]:
        keys = []
        for modality in STATE_MODALITIES:
            keys += [name for name, observable in self.env._observables.items()
                     if observable.modality == modality and observable.is_enabled()
                     and observable.is_active()]
        return keys

    def _state_names(self) -> tuple[str, ...]:
        names: list[str] = []
        for key in self._state_keys:
            size = np.asarray(self._obs[key]).size
            names += [key] if size == 1 else [f"{key}_{i}" for i in range(size)]
        return tuple(names)

    def _sim_reset(self, seed: int | None) -> None:
        if seed is not None:  # in place: the placement sampler holds the same generator
            self.env.rng.bit_generator.state = np.random.default_rng(int(seed)).bit_generator.state
        self._obs = self.env.reset()

    def _sim_step(self, action: np.ndarray) -> tuple[float, bool]:
        self._obs, reward, _, _ = self.env.step(action)
        return float(reward), bool(self.env._check_success())

    def _state(self) -> np.ndarray:
        return np.concatenate([np.asarray(self._obs[k], np.float64).ravel()
                               for k in self._state_keys]).astype(np.float32)

    def _render_scene(self):
        return self.env.sim.model._model, self.env.sim.data._data

    def _joint_state(self) -> JointState:
        model = self.env.sim.model._model
        if model is not self._joints_model:  # rebuilt by a hard reset
            self._joints, self._joints_model = ModelJoints(model, self._joint_names), model
        return self._joints.read(self.env.sim.data._data)

    def close(self) -> None:
        super().close()
        self.env.close()
