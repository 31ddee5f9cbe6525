"""The settings every simulator of the bridge takes (the sim_bridge node's parameters)."""

from __future__ import annotations

import dataclasses

REWARD_MODES = ("sparse", "success", "dense")


@dataclasses.dataclass(frozen=True)
class EnvOptions:
    """Episode, observation and reward settings shared by all simulators.

    reward: "sparse" is the paper's (Meta-World: success - 1, as the reference; the others:
    1 on success, else 0); "success" is 1 on success, else 0, everywhere; "dense" is the
    simulator's own shaped reward.
    """

    seed: int = 0
    max_episode_steps: int = 0         # 0: the simulator's default episode length
    action_repeat: int = 1             # simulator steps per action (reward summed, success any)
    cameras: tuple[str, ...] = ()      # named cameras; empty: state only, nothing rendered
    image_size: int = 64               # square images of this many pixels
    use_state: bool = True             # put the state vector in observations
    action_noise: bool = True          # Kitchen: robot/object noise with the reference ratios
    reward: str = "sparse"
    terminate_on_success: bool = False  # end the episode (is_terminal) at the first success

    def __post_init__(self) -> None:
        if self.max_episode_steps < 0:
            raise ValueError(f"max_episode_steps must be >= 0, got {self.max_episode_steps}")
        if self.action_repeat < 1:
            raise ValueError(f"action_repeat must be >= 1, got {self.action_repeat}")
        if self.image_size < 1:
            raise ValueError(f"image_size must be >= 1, got {self.image_size}")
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
