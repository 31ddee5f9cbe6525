"""The settings every simulator of the bridge takes (the sim_bridge node's parameters)."""

from __future__ import annotations

import dataclasses

from myoe_robot_interface.settings import describe, setting

REWARD_MODES = ("sparse", "success", "dense")


@dataclasses.dataclass(frozen=True)
class EnvOptions:
    """Episode, observation and reward settings shared by all simulators.

    reward: "sparse" is the paper's (Meta-World: success - 1, as the reference; the others:
    1 on success, else 0); "success" is 1 on success, else 0, everywhere; "dense" is the
    simulator's own shaped reward.
    """

    seed: int = setting(0, "seed of the simulator's randomness")
    max_episode_steps: int = setting(0, "actions per episode (0: the simulator's default: "
                                     "Meta-World 500, robosuite 1000, Kitchen 280 simulator "
                                     "steps)", low=0)
    action_repeat: int = setting(1, "simulator steps per action (reward summed, success if "
                                 "any)", low=1)
    cameras: tuple[str, ...] = setting((), "camera names (none: state only, no rendering)",
                                       items=str)
    image_size: int = setting(64, "square image size (pixels)", low=1)
    use_state: bool = setting(True, "send the state vector")
    action_noise: bool = setting(True, "Kitchen: robot and object noise with the reference's "
                                 "ratios")
    reward: str = setting("sparse", "sparse (the paper's: Meta-World success - 1, else "
                          "success) | success | dense")
    terminate_on_success: bool = setting(False, "end the episode at the first success")

    def __post_init__(self) -> None:
        for name, d in describe(EnvOptions).items():  # checked here too: no ROS in between
            if d.low is not None and getattr(self, name) < d.low:
                raise ValueError(f"{name} must be >= {d.low}, got {getattr(self, name)}")
        if self.reward not in REWARD_MODES:
            raise ValueError(f"reward must be one of {REWARD_MODES}, got {self.reward!r}")
        if not self.use_state and not self.cameras:
            raise ValueError("use_state is false and no cameras are named: observations would "
                             "be empty")
        if len(set(self.cameras)) != len(self.cameras):
            raise ValueError(f"cameras are named twice: {list(self.cameras)}")
        object.__setattr__(self, "cameras", tuple(self.cameras))

    def episode_steps(self, default: int) -> int:
        return self.max_episode_steps or default
