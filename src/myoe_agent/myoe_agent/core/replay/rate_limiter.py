"""Samples-per-insert rate limiting: holds the learner, and a simulated actor, to a train ratio.

Like Reverb's SampleToInsertRatio, on both sides. Counting in steps: `inserted` rows arrived
from actors, `sampled` rows handed to the learner (B x T per batch). A batch of n rows may be
sampled when

    table size >= min_size_to_sample   and   samples_per_insert * inserted + error_buffer
                                               >= sampled + n

so with samples_per_insert = train_ratio (32 in the reference: 8 x 64 = 512 rows per batch,
one batch per 16 environment steps) the learner runs at most error_buffer rows ahead of the
ratio. samples_per_insert = 0 switches the ratio off (only the minimum size applies), e.g. for
offline training on demonstrations. Demonstrations loaded at start do not count as inserted.

The insert side: an actor may start another episode unless the learner lags the ratio by more
than the error buffer,

    samples_per_insert * inserted - sampled  >  max(error_buffer, n_last)

(n_last: the rows of the last sampled batch, so the two sides can never wait for each other:
the learner waits only while the lag is below n - error_buffer). A robot cannot pause
mid-episode, so a held actor waits before its next reset, and only a lockstep simulation is
held at all (the actor decides: its hold_for_learner parameter); a real robot never waits.
Without the insert side the achieved ratio floats with machine load: a slow learner made 4
replayed steps per env step against the configured 32 in one measured run.
"""

from __future__ import annotations


class SampleToInsertRatio:
    """Decides whether a batch may be sampled now, and counts what was inserted and sampled."""

    def __init__(self, samples_per_insert: float, min_size_to_sample: int,
                 error_buffer: float) -> None:
        if samples_per_insert < 0:
            raise ValueError(f"samples_per_insert must be >= 0 (0: no ratio), got "
                             f"{samples_per_insert}")
        if min_size_to_sample < 1:
            raise ValueError(f"min_size_to_sample must be at least 1 step, got "
                             f"{min_size_to_sample}")
        if error_buffer < 0:
            raise ValueError(f"error_buffer must be >= 0, got {error_buffer}")
        self.samples_per_insert = float(samples_per_insert)
        self.min_size_to_sample = int(min_size_to_sample)
        self.error_buffer = float(error_buffer)
        self.inserted = 0
        self.sampled = 0
        self.last_batch = 0  # rows of the last sampled batch

    def insert(self, steps: int) -> None:
        self.inserted += int(steps)

    def sample(self, steps: int) -> None:
        self.sampled += int(steps)
        self.last_batch = int(steps)

    def allowance(self) -> float:
        """Rows that may still be sampled before the next insert (inf without a ratio)."""
        if not self.samples_per_insert:
            return float("inf")
        return self.samples_per_insert * self.inserted + self.error_buffer - self.sampled

    def check(self, table_size: int, steps: int) -> str:
        """Why a batch of `steps` rows may not be sampled now; "" when it may."""
        if table_size < self.min_size_to_sample:
            return (f"the replay holds {table_size} steps, sampling starts at "
                    f"{self.min_size_to_sample}")
        if self.allowance() < steps:
            return (f"rate limited: {self.sampled} steps sampled for {self.inserted} inserted "
                    f"(samples_per_insert {self.samples_per_insert:g}, error_buffer "
                    f"{self.error_buffer:g}); a batch of {steps} steps waits for more inserts")
        return ""

    def lag(self) -> float:
        """Rows the learner owes the ratio (negative: it is ahead)."""
        return self.samples_per_insert * self.inserted - self.sampled

    def insert_check(self, table_size: int) -> str:
        """Why an actor should wait before its next episode; "" when it may go on. Never holds
        without a ratio, nor before the table is big enough for the learner to sample."""
        if not self.samples_per_insert or table_size < self.min_size_to_sample:
            return ""
        limit = max(self.error_buffer, float(self.last_batch))
        if self.lag() > limit:
            return (f"learner behind the train ratio: {self.sampled} steps sampled for "
                    f"{self.inserted} inserted (samples_per_insert "
                    f"{self.samples_per_insert:g}); it owes {self.lag() - limit:.0f} steps "
                    f"beyond the error buffer")
        return ""
