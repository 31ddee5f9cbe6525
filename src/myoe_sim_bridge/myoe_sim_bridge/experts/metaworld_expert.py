"""Meta-World's own scripted policies (`metaworld.policies`) as experts for every v3 task.

The policies read the 39-d state (hand, gripper, objects, previous frame, goal); tasks whose
policy needs the goal position (reach, push, pick-place, ...) need the bridge's
`goal_observable` (on by default, as in MT1). Their actions can exceed [-1, 1]; they are
clipped to the action bounds here, so what is recorded is what the env applies.
"""

from __future__ import annotations

import warnings

import numpy as np

from myoe_robot_interface.env_api import Obs, SimEnv

STATE_DIM = 39


def metaworld_expert_tasks() -> list[str]:
    from metaworld.policies import ENV_POLICY_MAP
    return sorted(ENV_POLICY_MAP)


class MetaWorldExpert:
    """The task's Meta-World policy, acting on the observation's state vector."""

    def __init__(self, task: str) -> None:
        from metaworld.policies import ENV_POLICY_MAP
        if task not in ENV_POLICY_MAP:
            raise ValueError(f"Meta-World has no scripted policy for {task!r}; it has "
                             f"{', '.join(sorted(ENV_POLICY_MAP))}")
        self.task = task
        self.policy = ENV_POLICY_MAP[task]()
        self._low = self._high = None

    def reset(self, env: SimEnv) -> None:
        spec = env.spec
        if spec.state_dim != STATE_DIM:
            raise ValueError(f"the Meta-World expert reads the {STATE_DIM}-d state; this robot "
                             f"has state_dim {spec.state_dim} (is use_state off?)")
        self._low = np.asarray(spec.action_low, np.float32)
        self._high = np.asarray(spec.action_high, np.float32)

    def act(self, obs: Obs) -> np.ndarray:
        if self._low is None:
            raise RuntimeError("call reset(env) before act")
        state = np.asarray(obs["state"], np.float64)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # "Constant(s) may be too high": clipped below
            action = self.policy.get_action(state)
        return np.clip(np.asarray(action, np.float32), self._low, self._high)
