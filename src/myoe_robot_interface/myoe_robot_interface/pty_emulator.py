"""The base of the drivers' device emulators: a device on a pseudo-terminal, answered by a
thread, so a driver opens `port` and talks to it byte for byte as to the real serial device.

A subclass holds the device's state and implements two steps, both called with `lock` held:
`advance(dt)` moves the device on by dt seconds of its clock, and `respond(data, now)` returns
the bytes the device sends after receiving `data` (b"" when nothing arrived within a period),
which is also where a device that reports on its own (a feedback rate) sends that.
`serve(emulator, banner)` is the executable's main loop: it prints the port and runs until
Ctrl-C or SIGTERM.
"""

from __future__ import annotations

import os
import select
import signal
import threading
import time
import tty
from collections.abc import Callable


class PtyEmulator:
    """A device on one pseudo-terminal; a subclass sets its state up, then calls this
    `__init__`, which opens the terminal and starts the thread."""

    def __init__(self, name: str, period_s: float,
                 clock: Callable[[], float] = time.monotonic) -> None:
        """`clock` (seconds) drives the device's motion: real time by default; a test may pass
        a clock it advances itself (a simulated clock may stand still)."""
        self.period_s = period_s
        self.clock = clock
        self.lock = threading.Lock()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port = os.ttyname(self._slave)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=name, daemon=True)
        self._thread.start()

    def advance(self, dt: float) -> None:
        raise NotImplementedError

    def respond(self, data: bytes, now: float) -> bytes:
        raise NotImplementedError

    def hang_up(self) -> None:
        """Close the pseudo-terminal mid-run: the driver's port fails with EIO."""
        self._stop.set()
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass
        self._master = self._slave = -1

    def close(self) -> None:
        self.hang_up()

    def _run(self) -> None:
        last = self.clock()
        while not self._stop.is_set():
            try:
                ready, _, _ = select.select([self._master], [], [], self.period_s)
                data = os.read(self._master, 4096) if ready else b""
            except (OSError, ValueError):
                return
            now = self.clock()
            with self.lock:
                if now > last:
                    self.advance(now - last)
                    last = now
                out = self.respond(data, now)
            if out:
                try:
                    os.write(self._master, out)
                except OSError:
                    return


def serve(emulator: PtyEmulator, banner: str) -> int:
    """Print `banner` (which names the port), then run until Ctrl-C or SIGTERM; close."""
    signal.signal(signal.SIGTERM, signal.default_int_handler)  # stop cleanly on SIGTERM too
    print(banner, flush=True)
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        pass
    finally:
        emulator.close()
    return 0
