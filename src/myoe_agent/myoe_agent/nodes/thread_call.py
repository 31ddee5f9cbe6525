"""A service call made from a thread of its own (not the executor's), that gives up cleanly."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


def call_from_thread(client, request, timeout: float, cancel: threading.Event,
                     stopping: Callable[[], bool]):
    """The answer, or None once `cancel` is set, `stopping()` says so or `timeout` passes; then
    the request is withdrawn from the client, never left pending. The executor answers it, so
    this thread only waits. A service not ready yet: a 0.5 s pause (or until `cancel`), None."""
    if cancel.is_set() or stopping():
        return None
    if not client.service_is_ready():
        cancel.wait(0.5)
        return None
    done = threading.Event()
    future = client.call_async(request)
    future.add_done_callback(lambda _: done.set())
    end = time.monotonic() + timeout
    while not done.wait(0.1):
        if cancel.is_set() or stopping() or time.monotonic() > end:
            client.remove_pending_request(future)
            return None
    return future.result()
