"""The replay's settings (the replay_server node declares one parameter per field, the labels'
as label_<field>)."""

from __future__ import annotations

import dataclasses

from myoe_agent.core.conf.config import RuntimeConfig
from myoe_agent.core.data.labels import LabelConfig
from myoe_robot_interface.settings import setting


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """Replay settings (reference: 5e5-step replay, uniform sampling, train ratio 32)."""

    capacity: int = setting(500_000, "main table capacity in steps (FIFO eviction of whole "
                            "episodes)", low=1)
    positive_capacity: int = setting(500_000, "positive table capacity in steps (experts kept "
                                     "on top)", low=1)
    # the agent config's by default: one train ratio (core.conf.train_ratio)
    samples_per_insert: float = setting(RuntimeConfig.train_ratio, "train ratio: sampled "
                                        "steps per inserted step, the agent's "
                                        "runtime.train_ratio (0: no limit)", low=0.0)
    min_size_to_sample: int = setting(64, "main-table steps before any sampling", low=1)
    error_buffer: float = setting(4096.0, "steps the learner may run ahead of the ratio",
                                  low=0.0)
    max_sample_wait_s: float = setting(10.0, "cap on the wait of a sample or may_insert "
                                       "request", low=0.0)
    max_batch_steps: int = setting(1 << 20, "a sample of more than this many steps (B x T) "
                                   "is refused", low=1)
    on_corrupt: str = setting("quarantine", "a corrupt file at start: quarantine (move to "
                              "corrupt/, log an error) or fail")
    seed: int = setting(0, "sampling seed")
    labels: LabelConfig = LabelConfig()  # the node declares its fields as label_<name>

    def __post_init__(self) -> None:
        if self.on_corrupt not in ("quarantine", "fail"):
            raise ValueError(f"on_corrupt must be quarantine or fail, got {self.on_corrupt!r}")
