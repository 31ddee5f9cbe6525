"""The next update's batches fetched while the current one trains: a bounded run-ahead.

The learner's batches come from the replay server over DDS, two or three per update at tens of
milliseconds each. Fetched one after the other between updates, they leave the learner waiting
for a large part of every update. A Prefetcher calls `fetch` (one update's batches) in a thread
of its own and queues what it returns, so that the batches of update k+1 are there when update
k ends.

`depth` bounds the run-ahead: at most `depth` fetches are begun and not yet taken by `get()`
(queued or in flight). The replay's rate limiter counts a main batch as sampled when it hands
the batch out, so the learner then holds at most `depth` batches that the limiter counted and
the agent has not trained on; a small depth keeps the train ratio's accounting as it was. With
depth 0 there is no thread: `get()` calls `fetch` in the caller's thread (fetch, then train).

`fetch(cancel)` returns an item, or None for "nothing this time" (the replay is not ready, or
the fetch was cancelled): it is called again. It must give up soon after `cancel` is set; the
Prefetcher sets it in `close()`. An exception of `fetch` ends the thread and is raised by
`get()` in the consumer's thread.
"""

from __future__ import annotations

import queue
import threading
import time
from collections.abc import Callable


class _Failed:
    def __init__(self, error: BaseException) -> None:
        self.error = error


class Prefetcher[T]:
    """Runs `fetch` up to `depth` items ahead of `get()`; see the module docstring."""

    def __init__(self, fetch: Callable[[threading.Event], T | None], depth: int,
                 name: str = "prefetch") -> None:
        if not isinstance(depth, int) or depth < 0:
            raise ValueError(f"the prefetch depth must be an integer >= 0 (0: no prefetching), "
                             f"got {depth!r}")
        self.depth = depth
        self.cancel = threading.Event()
        self.waited_s = 0.0  # time get() spent waiting for an item (depth 0: fetching it)
        self.fetched = 0  # items fetch returned (not None)
        self._fetch = fetch
        self._ready: queue.SimpleQueue = queue.SimpleQueue()
        self._slots = threading.Semaphore(depth)
        self._error: BaseException | None = None
        self._thread: threading.Thread | None = None
        if depth:
            self._thread = threading.Thread(target=self._run, name=name, daemon=True)
            self._thread.start()

    def get(self, timeout: float = 0.1) -> T | None:
        """The next item, or None when none came within `timeout` s (depth 0: when the fetch
        returned None), or once closed: ask again. Raises what the fetch raised."""
        if self._error is not None:
            raise self._error
        if self.cancel.is_set():
            return None
        start = time.monotonic()
        try:
            if not self.depth:
                item = self._fetch(self.cancel)
                self.fetched += item is not None
                return item
            try:
                item = self._ready.get(timeout=timeout)
            except queue.Empty:
                return None
        finally:
            self.waited_s += time.monotonic() - start
        if isinstance(item, _Failed):
            self._error = item.error
            raise item.error
        self._slots.release()  # taken: the thread may begin another fetch
        return item

    def _run(self) -> None:
        while not self.cancel.is_set():
            if not self._slots.acquire(timeout=0.1):
                continue  # `depth` items are queued or in flight
            try:
                item = self._fetch(self.cancel)
            except BaseException as err:  # noqa: BLE001 - raised again in the consumer
                self._ready.put(_Failed(err))
                return
            if item is None or self.cancel.is_set():
                self._slots.release()
                continue
            self.fetched += 1
            self._ready.put(item)

    @property
    def queued(self) -> int:
        """Items fetched and not yet taken."""
        return self._ready.qsize()

    def close(self) -> None:
        """Cancel the fetch in flight, end the thread and drop what is queued."""
        self.cancel.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        while not self._ready.empty():
            self._ready.get_nowait()

    def __enter__(self) -> Prefetcher[T]:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
