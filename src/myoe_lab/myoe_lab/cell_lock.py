"""One sweep at a time on a cell: an advisory lock (flock) that sweeps sharing a root take
before they run a cell, so that two of them (e.g. one per core, `--agents myoe` and `--agents
mbc`, or the same grid twice by mistake) never run the same cell, nor remove each other's run
directory as an unfinished one. The lock file lives beside the cells (`<root>/.locks/`), not
in the run directory that a rerun removes; the kernel drops the lock when its holder exits,
however it ends, so a crashed sweep leaves no stale lock behind."""

from __future__ import annotations

import fcntl
import os
from pathlib import Path


class CellLock:
    """`with CellLock(path) as held:` held is True when this process has the cell, False when
    another process holds it (nothing waits)."""

    def __init__(self, path: str | os.PathLike) -> None:
        self.path = Path(path)
        self._fd: int | None = None

    def __enter__(self) -> bool:
        self.path.parent.mkdir(parents=True, exist_ok=True)
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return False
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())  # who holds it, for a person looking
        self._fd = fd
        return True

    def __exit__(self, *exc) -> None:
        if self._fd is not None:
            fcntl.flock(self._fd, fcntl.LOCK_UN)
            os.close(self._fd)
            self._fd = None
