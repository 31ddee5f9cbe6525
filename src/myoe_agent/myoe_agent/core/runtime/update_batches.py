"""What one learner update trains on, sampled from the replay: a main batch with the demo
bootstrap's demo sequences mixed in (core.runtime.demo_mix), a positive batch when the config asks
for one, or in pretraining a demo-only batch. The learner node samples through its replay/sample
client and hands these methods to a core.runtime.prefetch.Prefetcher.

`sample(table, batch_size, wait_s, cancel)` returns (columns, "") or (None, why not); a miss
of "main" or "expert" is for it to pace (the node pauses 0.2 s), "positive" is asked with
wait_s 0 and may miss (no successful episode yet): the update then goes without it.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Mapping

import numpy as np

from myoe_agent.core.replay.server import NO_DEMOS
from myoe_agent.core.runtime.demo_mix import mix_demos

Columns = Mapping[str, np.ndarray]
Sample = Callable[[str, int, float, threading.Event], tuple[Columns | None, str]]


def service_sample(service, sequence_length: int) -> Sample:
    """`sample` over a core.replay ReplayService in this process (sequences of
    `sequence_length` rows; the service waits up to its own max_sample_wait_s)."""
    def sample(table: str, batch_size: int, wait: float, cancel: threading.Event):
        result = service.sample(table, batch_size, sequence_length, wait)
        return (result.sequences.columns, "") if result.ready else (None, result.message)
    return sample


class NoDemos(Exception):
    """The replay holds no demonstrations (an "expert" sample said so)."""


@dataclasses.dataclass(frozen=True)
class UpdateBatches:
    main: Columns
    positive: Columns | None
    demo_sequences: int  # of main's sequences, the first ones


class ReplayBatches:
    """One update's batches at a time, through `sample`; see the module docstring."""

    def __init__(self, sample: Sample, batch_size: int, demo_rows: int, use_positive: bool,
                 on_no_demos: Callable[[str], None] = lambda why: None) -> None:
        self.sample = sample
        self.batch_size = batch_size
        self.demo_rows = demo_rows  # demo sequences per main batch; 0 once the replay has none
        self.use_positive = use_positive
        self.on_no_demos = on_no_demos
        self.waiting = ""  # why the last main batch was not ready ('' once it was)

    def demos(self, cancel: threading.Event) -> Columns | None:
        """A pretraining batch of demo sequences, or None (ask again); NoDemos when the replay
        has none."""
        batch, why = self.sample("expert", self.batch_size, 1.0, cancel)
        if batch is None and NO_DEMOS in why:
            raise NoDemos(why)
        return batch

    def update(self, cancel: threading.Event) -> UpdateBatches | None:
        """A main batch (with demo sequences) and a positive one, or None (ask again)."""
        batch, self.waiting = self.sample("main", self.batch_size, 1.0, cancel)
        if batch is None:  # `waiting`: the replay's reason, for the learner to say
            return None
        mixed = 0
        if self.demo_rows:
            demos, why = self.sample("expert", self.demo_rows, 1.0, cancel)
            if demos is None and NO_DEMOS in why:
                self.demo_rows = 0
                self.on_no_demos(why)
            elif demos is not None:
                batch, mixed = mix_demos(batch, demos), self.demo_rows
        positive = self.sample("positive", self.batch_size, 0.0, cancel)[0] \
            if self.use_positive else None
        return UpdateBatches(batch, positive, mixed)
