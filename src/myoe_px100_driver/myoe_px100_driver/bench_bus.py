"""bench_bus: how long the PX100 driver's bus transactions take, on the emulated bus (default) or
on a real arm (`--port /dev/ttyDXL`, which only reads, never moves it): one control tick's
group sync read of load/velocity/position, its sync write of goal positions, and a ping.

  ./myoe run myoe_px100_driver px100_bench_bus [--port PORT] [--count 500]

On a pseudo-terminal the numbers measure the Python stack (dynamixel-sdk, pyserial, the
emulator's thread), not the wire: on a real U2D2 at 1 Mbps one sync read of five servos moves
124 bytes (about 1.2 ms), each servo waits its Return Delay Time (500 us by default) before it
answers, and the adapter adds its latency (1 ms with the udev rule's latency timer, 16 ms
without).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from myoe_px100_driver import xl430
from myoe_px100_driver.dynamixel_bus import DynamixelBus
from myoe_px100_driver.emulator import DynamixelBusEmulator

IDS = [1, 2, 3, 4, 5]


def _time(call, count: int) -> np.ndarray:
    times = np.empty(count)
    for i in range(count):
        start = time.perf_counter()
        call()
        times[i] = time.perf_counter() - start
    return times * 1e3


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--port", default="", help="a real bus (read-only use); default: the "
                        "emulator")
    parser.add_argument("--baud-rate", type=int, default=1_000_000)
    parser.add_argument("--count", type=int, default=500)
    args = parser.parse_args(argv)
    emulator = None if args.port else DynamixelBusEmulator()
    bus = DynamixelBus(args.port or emulator.port, args.baud_rate, retries=0)
    bus.open()
    try:
        goals = {i: int(bus.read(i, xl430.PRESENT_POSITION, 4)) for i in IDS}
        cases = {
            "sync read 126..135 x5": lambda: bus.sync_read(xl430.STATE_ADDR,
                                                           xl430.STATE_LENGTH, IDS),
            "ping": lambda: bus.ping(1),
        }
        if emulator is not None:  # never command a real arm from a benchmark
            cases["sync write goal x5"] = lambda: bus.sync_write(xl430.GOAL_POSITION, 4, goals)
        where = "emulated bus (pseudo-terminal)" if emulator else f"{args.port}"
        print(f"bench_bus on {where}, {args.count} of each, low latency: {bus.low_latency}")
        tick = 0.0
        for name, call in cases.items():
            ms = _time(call, args.count)
            if name != "ping":
                tick += float(np.mean(ms))
            print(f"  {name:<24} mean {ms.mean():6.3f} ms  median {np.median(ms):6.3f}  "
                  f"p99 {np.percentile(ms, 99):6.3f}  max {ms.max():6.3f}")
        print(f"  one control tick (read + write) {tick:.3f} ms: bus-bound rate limit about "
              f"{1000 / tick:.0f} Hz")
    finally:
        bus.close()
        if emulator is not None:
            emulator.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
