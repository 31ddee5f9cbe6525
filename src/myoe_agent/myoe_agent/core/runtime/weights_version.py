"""The version of a run's last published weights, kept in its run directory.

myoe_msgs/PolicyWeights.version "increases with every publication": an actor, a listener or a
log reading the versions must never see one go back. A learner resumed from its checkpoint is
a new process, and it may also have published after that checkpoint before it stopped, so the
count cannot come from the checkpoint. It is kept in `<run_dir>/weights_version` instead, written
(atomically) before each publication, and a resumed learner goes on from it.
"""

from __future__ import annotations

import os
from pathlib import Path

FILE_NAME = "weights_version"


class WeightsVersion:
    """The publication counter of one run directory (none: counts from 0 in memory)."""

    def __init__(self, run_dir: str | os.PathLike | None) -> None:
        self.path = Path(run_dir) / FILE_NAME if run_dir else None
        self.value = self._read()

    def _read(self) -> int:
        if self.path is None or not self.path.exists():
            return 0
        text = self.path.read_text().strip()
        try:
            value = int(text)
        except ValueError:
            raise ValueError(f"{self.path} holds {text!r}, not the last published weights "
                             f"version (an integer); delete it to count from 0") from None
        if value < 0:
            raise ValueError(f"{self.path} holds a negative version ({value})")
        return value

    def next(self) -> int:
        """The version of the publication about to go out (kept on disk first)."""
        self.value += 1
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            tmp = self.path.with_name(FILE_NAME + ".tmp")
            tmp.write_text(f"{self.value}\n")
            os.replace(tmp, self.path)
        return self.value
