"""A directory of numbered checkpoints: find the latest, name the next, keep the last K.

A checkpoint counts only once `commit` has written its name to `latest`, so a crash while
writing leaves the previous checkpoint as the one to resume from.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path


class CheckpointDir:
    def __init__(self, directory: str | os.PathLike, keep: int = 2) -> None:
        if keep < 1:
            raise ValueError(f"keep must be at least 1, got {keep}")
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)
        self.keep = keep

    def latest(self) -> Path | None:
        marker = self.directory / "latest"
        if not marker.exists():
            return None
        path = self.directory / marker.read_text().strip()
        if not path.exists():
            raise FileNotFoundError(f"{marker} names {path.name}, which does not exist")
        return path

    def next_path(self, step: int) -> Path:
        return self.directory / f"ckpt-{step:09d}"

    def commit(self, path: Path) -> None:
        tmp = self.directory / "latest.tmp"
        tmp.write_text(path.name + "\n")
        os.replace(tmp, self.directory / "latest")
        old = sorted(p for p in self.directory.glob("ckpt-*") if p != path)
        for stale in old[:max(0, len(old) - (self.keep - 1))]:
            shutil.rmtree(stale) if stale.is_dir() else stale.unlink()
