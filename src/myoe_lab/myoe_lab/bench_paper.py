"""Seconds per update of the paper-size model (`paper_12m`, 12.6M parameters), batch 16 x 64,
imagination 15, with a 64x64 camera and state only, at 1 and 2 torch threads, in the precision
`runtime.autocast: auto` chooses on this CPU; each row in its own process (bench_agent).

The reference figures are a public torch reimplementation of DreamerV3 at the same size and
batch, fp32, 2 threads, measured side by side with this stack on an AMD EPYC (AVX2) of this
class (issue 14): 16.7 s per update with 64x64 pixels, 7.1 s state only. The targets are twice
its speed. On another CPU, or with other jobs on the cores, the reference does not apply: what
this section measures is this stack on this machine, with the load printed.

    ./myoe run myoe_lab bench --only paper
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable

PEER_S = {"pixels": 16.7, "state": 7.1}  # the reference, 2 threads, fp32 (see the docstring)
TARGET_S = {"pixels": 8.0, "state": 3.5}


def measure(mode: str, threads: int, updates: int, timeout: float,
            autocast: str | None = None) -> dict | None:
    """One bench_agent row of paper_12m in its own process (runtime.autocast `autocast`, else
    the preset's), or None (failed or timed out)."""
    from myoe_lab.bench_agent import measure_in_child

    return measure_in_child(["--preset", "paper_12m", "--updates", str(updates), "--warmup",
                             "1", "--acts", "5", "--threads", str(threads)]
                            + (["--state-only"] if mode == "state" else [])
                            + (["--set", f"runtime.autocast={autocast}"] if autocast else []),
                            timeout)


def run(say: Callable[[str], None], updates: int = 2, timeout: float = 900.0) -> None:
    """The four rows in the precision `auto` chooses; where that is bf16 (a CPU with native
    bf16), the 2-thread rows once more in fp32, the reference's precision: the reference's
    figures are compared with fp32 rows only (and they are another CPU's)."""
    for mode in ("pixels", "state"):
        for threads in (1, 2):
            load = os.getloadavg()[0]
            row = measure(mode, threads, updates, timeout)
            say(_line(mode, threads, row, timeout, load))
            if threads == 2 and row is not None and row.get("autocast") == "bf16":
                load = os.getloadavg()[0]
                say(_line(mode, threads, measure(mode, threads, updates, timeout, "none"),
                          timeout, load))


def _line(mode: str, threads: int, row: dict | None, timeout: float, load: float) -> str:
    from myoe_lab.bench_agent import precision

    label = f"paper_12m {mode:<6} {threads} thread{'s' if threads > 1 else ' '}"
    if row is None:
        return f"{label}  failed or ran past {timeout:g} s  [load {load:.1f}]"
    seconds = row["median_s"]
    times = ", ".join(f"{t:.1f}" for t in row["times_s"])
    line = (f"{label}  {seconds:6.1f} s/update (timed: {times}; {precision(row)})  "
            f"params {row['params']['total']:,}  peak {row['peak_mib']:.0f} MiB")
    if threads == 2 and row.get("autocast") == "bf16":
        line += f"  (bf16: not comparable with the fp32 reference {PEER_S[mode]} s)"
    elif threads == 2:
        ratio = PEER_S[mode] / seconds
        line += (f"  reference {PEER_S[mode]} s fp32 on an AVX2 EPYC (x{ratio:.2f} its speed; "
                 f"on another CPU only indicative), target {TARGET_S[mode]} s")
    return f"{line}  [load {load:.1f}]"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--updates", type=int, default=2, help="timed updates per row")
    parser.add_argument("--timeout", type=float, default=900.0, help="seconds per row")
    args = parser.parse_args(argv)
    run(lambda line: print(line, flush=True), args.updates, args.timeout)
    return 0


if __name__ == "__main__":
    sys.exit(main())
