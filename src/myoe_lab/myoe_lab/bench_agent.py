"""Benchmark the agent: updates/s, acting latency, parameter counts and peak memory per preset.

    ros2 run myoe_lab bench_agent [--presets cpu tiny ...] [--agent myoe] [--updates 20]
                                    [--device cpu] [--threads 2] [--set ssm.deter=128 ...]

Each preset runs in a fresh subprocess, so its peak resident memory is its own. Batches are
random episodes in the replay format (batch_size x sequence_length of the preset; --batch and
--length override them, default 16 x 64 as in the reference). State presets use a Meta-World
sized robot (39-d state, 3-d goal, 4-d action); pixel presets add one 64x64 camera.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

PIXEL_PRESETS = ("pixels_cpu", "paper_12m")
PAPER_PARAMS = 12_000_000


def bench_spec(preset: str, state_only: bool = False):
    from myoe_robot_interface.spec import RobotSpec
    cams = ("corner",) if preset in PIXEL_PRESETS and not state_only else ()
    return RobotSpec(robot="bench", task="bench", state_dim=39, action_dim=4,
                     action_low=(-1.0,) * 4, action_high=(1.0,) * 4, camera_names=cams,
                     goal_dim=3, max_episode_steps=500)


def run_one(args: argparse.Namespace) -> dict:
    """Benchmark one preset in this process; returns the measurements."""
    import numpy as np
    import torch

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.runtime.agent import Agent
    from myoe_agent.core.runtime.keep_freed_memory import keep_freed_memory
    from myoe_lab.synthetic import random_batch
    keep_freed_memory()  # as the learner's process does (core.loops.learner_loop)
    torch.set_num_threads(args.threads)
    overrides = dict(_parse_set(args.set))
    if args.batch:
        overrides["runtime.batch_size"] = args.batch
    if args.length:
        overrides["runtime.sequence_length"] = args.length
    config = load_config(args.preset, args.agent, overrides)
    spec = bench_spec(args.preset, args.state_only)
    agent = Agent(config, spec, device=args.device)
    batch = random_batch(spec, agent.batch_size, agent.sequence_length)
    for _ in range(args.warmup):
        agent.train(batch)
    times = []
    for i in range(args.updates):
        start = time.perf_counter()
        agent.train(batch)
        if args.device == "cuda":
            torch.cuda.synchronize()
        times.append(time.perf_counter() - start)
        print(f"  {args.preset}: update {i + 1}/{args.updates} {times[-1] * 1e3:.0f} ms",
              file=sys.stderr, flush=True)
    obs = {k: v[:1, 0] for k, v in batch.items() if k in spec.observation_shapes()}
    obs["is_first"] = np.array([True])
    _, state = agent.act(obs, None, "train")
    obs["is_first"] = np.array([False])
    act_times = []
    for _ in range(args.acts):
        start = time.perf_counter()
        _, state = agent.act(obs, state, "train")
        act_times.append(time.perf_counter() - start)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    if args.device == "cuda":
        peak = torch.cuda.max_memory_allocated() / 2 ** 20
    return {"preset": args.preset, "agent": args.agent, "batch": agent.batch_size,
            "cameras": len(spec.camera_names), "median_s": statistics.median(times),
            "times_s": times,
            "length": agent.sequence_length, "updates_per_s": 1.0 / statistics.median(times),
            "best_updates_per_s": 1.0 / min(times),
            "act_ms": 1e3 * statistics.median(act_times), "params": agent.parameter_counts(),
            "peak_mib": peak, "memory": "cuda max allocated" if args.device == "cuda"
            else "process peak RSS", "device": args.device, "threads": args.threads,
            "autocast": agent.autocast, "autocast_setting": agent.config.runtime.autocast,
            "autocast_reason": agent.autocast_reason}


def measure_in_child(options: list[str], timeout: float | None) -> dict | None:
    """run_one's result in a fresh `bench_agent` process given `options` (its own peak memory),
    or None if it failed or ran past `timeout` seconds; its progress lines are not shown."""
    cmd = [sys.executable, "-m", "myoe_lab.bench_agent", *options]
    try:
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                              text=True, env=os.environ.copy(), timeout=timeout)
    except subprocess.TimeoutExpired:
        return None
    found = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
    return json.loads(found[-1][len("RESULT "):]) if not proc.returncode and found else None


def _parse_set(items: list[str]):
    for item in items:
        key, sep, value = item.partition("=")
        if not sep:
            raise SystemExit(f"--set needs key=value, got {item!r}")
        try:
            yield key, json.loads(value)
        except json.JSONDecodeError:
            yield key, value


def precision(result: dict) -> str:
    """What the row trained in: "bf16" or "fp32", and "auto" where auto chose it."""
    chosen = "bf16" if result.get("autocast") == "bf16" else "fp32"
    return chosen + (" auto" if result.get("autocast_setting") == "auto" else "")


def report(result: dict) -> str:
    total = result["params"]["total"]
    line = (f"{result['preset']:<10} {result['agent']:<10} {result['batch']}x{result['length']}"
            f"  {result['updates_per_s']:6.2f} updates/s (best {result['best_updates_per_s']:.2f},"
            f" {precision(result)})"
            f"  act {result['act_ms']:6.2f} ms  params {total:>11,}  peak "
            f"{result['peak_mib']:7.0f} MiB")
    if result["preset"] == "paper_12m":
        line += f"  ({100 * (total - PAPER_PARAMS) / PAPER_PARAMS:+.1f}% of the paper's 12M)"
    return line


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--presets", nargs="+", default=["tiny", "cpu", "pixels_cpu",
                                                          "paper_12m"])
    parser.add_argument("--preset", help=argparse.SUPPRESS)
    parser.add_argument("--agent", default="myoe")
    parser.add_argument("--updates", type=int, default=10)
    parser.add_argument("--warmup", type=int, default=2)
    parser.add_argument("--acts", type=int, default=200)
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--length", type=int, default=64)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--threads", type=int, default=1,
                        help="torch threads (1 is steadiest on a shared 2-core machine)")
    parser.add_argument("--state-only", action="store_true",
                        help="no camera for the pixel presets (their state-only figure)")
    parser.add_argument("--set", nargs="*", default=[], help="config overrides key=value")
    parser.add_argument("--json", action="store_true", help="print one JSON line per preset")
    args = parser.parse_args(argv)
    if args.preset:  # child process: one preset
        print("RESULT " + json.dumps(run_one(args)), flush=True)
        return
    if not args.json:
        from myoe_agent.core.model.precision import cpu_description
        print(f"cpu: {cpu_description()}", flush=True)
    for preset in args.presets:
        cmd = [sys.executable, "-m", "myoe_lab.bench_agent", "--preset", preset]
        for key in ("agent", "updates", "warmup", "acts", "batch", "length", "device",
                    "threads"):
            cmd += [f"--{key}", str(getattr(args, key))]
        cmd += ["--set", *args.set] if args.set else []
        cmd += ["--state-only"] if args.state_only else []
        proc = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, env=os.environ.copy())
        lines = [ln for ln in proc.stdout.splitlines() if ln.startswith("RESULT ")]
        if proc.returncode or not lines:
            print(f"{preset}: benchmark failed (exit {proc.returncode})", flush=True)
            continue
        result = json.loads(lines[-1][len("RESULT "):])
        print(json.dumps(result) if args.json else report(result), flush=True)


if __name__ == "__main__":
    main()
