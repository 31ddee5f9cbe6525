"""A sweep's cells side by side (`sweep --jobs N`): N cells at once, each its own `evaluate`
process with one torch thread and a ROS domain of its own (the sweep's, then ids it claims
besides), so two graphs never hear each other. Measured on 2 cores, two in-process cells side
by side gave 1.55x the throughput of one after the other with 2 threads each (docs/bench.txt,
"cell cost"). Ctrl-C or SIGTERM to the sweep is passed on to every running cell, which writes
what it has (run.json marked interrupted); no new cell starts; then the sweep ends as Ctrl-C
does (KeyboardInterrupt)."""

from __future__ import annotations

import concurrent.futures
import queue
import signal
from collections.abc import Callable

from myoe_robot_interface.ros_domain import claim_another_domain_id, claim_domain_id


def side_by_side(cells: list, run_one: Callable[..., None], jobs: int,
                 running: set) -> None:
    """`run_one(cell, protocol, domain=d)` for each (cell, protocol), `jobs` at once;
    `running`: the cells' processes now (signals are passed on to them)."""
    domains: queue.Queue[int] = queue.Queue()
    domains.put(claim_domain_id())  # the sweep's own (claimed already, or claimed now)
    for _ in range(jobs - 1):
        domains.put(claim_another_domain_id())
    stopping: list[int] = []

    def task(cell, protocol) -> None:
        if stopping:
            return
        domain = domains.get()
        try:
            run_one(cell, protocol, domain=domain)
        finally:
            domains.put(domain)

    def pass_on(signum: int, _frame=None) -> None:
        stopping.append(signum)
        for proc in list(running):
            proc.send_signal(signal.SIGTERM if signum == signal.SIGTERM else signal.SIGINT)

    previous = signal.signal(signal.SIGTERM, pass_on)
    pool = concurrent.futures.ThreadPoolExecutor(jobs, thread_name_prefix="cell")
    try:
        futures = [pool.submit(task, cell, protocol) for cell, protocol in cells]
        pending = set(futures)
        while pending:
            try:
                _, pending = concurrent.futures.wait(pending, timeout=0.5)
            except KeyboardInterrupt:
                pass_on(signal.SIGINT)
        for future in futures:
            future.result()  # a cell's error is the sweep's
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        signal.signal(signal.SIGTERM, previous)
    if stopping:
        raise KeyboardInterrupt
