"""One environment's episode as the actor sees it: its own buffer, episode id and mode.

An actor of a robot that steps N environments at once (a sim bridge with num_envs N) keeps one
slot per environment, so each env's episode is collected, labelled by its own id and sent to
the replay on its own, and each runs as a training or an evaluation episode of its own (the
mode is fixed when the episode starts; `set_mode` changes every running one). The agent's
recurrent state is not here: it is one batch for all N rows (a row restarts on its is_first).
"""

from __future__ import annotations

import dataclasses

from myoe_agent.core.loops.episode_buffer import EpisodeBuffer


@dataclasses.dataclass
class EnvSlot:
    buffer: EpisodeBuffer
    episode_id: int = 0
    mode: str = "train"  # of the episode running in this env

    def start(self, episode_id: int, mode: str) -> None:
        self.episode_id, self.mode = episode_id, mode
