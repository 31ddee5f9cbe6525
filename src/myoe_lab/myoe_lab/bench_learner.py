"""Benchmark of the learner in the graph: updates/s of the real learner node sampling the real
replay server over DDS, against the same learner's updates on batches sampled in its process.

  ./myoe run myoe_lab bench_learner [--seconds 30] [--preset cpu] [--depths 0 2]
                                      [--rounds 1] [--out FILE]

First a replay directory is filled with synthetic episodes of a Meta-World sized robot (39-d
state, 3-d goal, 4-d action, one 64x64 camera for the pixel presets; `--episode-steps` rows
each, every other one successful, and five expert ones). Then, in one run:
  - in-process (the baseline): the agent of `--preset` (the learner's default recipe, without
    its pretraining: online updates are measured) trains on batches sampled in this process
    from a ReplayService on that directory, one update's batches as the learner takes them
    (core.runtime.update_batches: a main batch with its demo sequences, a positive batch); measured
    before and after each round of graph rows, their ratios are to the mean of the two;
  - graph: a replay_server and a learner process (started as bringup starts them; the replay's
    ratio is off, as no actor inserts) over DDS on loopback, once per prefetch depth; updates/s
    from the learner's learner/stats over a window after warm-up, with the share of that window
    the training thread waited for batches (batch_wait_s).
Both sides run one torch thread (the learner's torch_threads default).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from myoe_agent.core.replay import ReplayConfig, ReplayService
from myoe_lab.bench_agent import bench_spec
from myoe_lab.bench_replay import chunks_of, synthetic_episode
from myoe_robot_interface.spec import RobotSpec

OVERRIDES = {"runtime.pretrain_updates": 0}  # online updates, as the learner runs most of a run
WARMUP_UPDATES = 3


def fill_replay(spec: RobotSpec, directory: str, steps: int, episode_steps: int) -> int:
    """Write `steps` steps of episodes (and five expert ones) to a replay directory; returns
    the episodes written."""
    service = ReplayService(spec, directory, ReplayConfig(samples_per_insert=0))
    rng = np.random.default_rng(0)
    count = max(1, steps // episode_steps)
    for i in range(5 + count):
        expert = i < 5
        success = episode_steps // 2 if expert or i % 2 else None
        episode = synthetic_episode(spec, episode_steps, rng, success_at=success)
        for chunk in chunks_of(episode, "bench", i, is_expert=expert):
            if not service.insert(chunk).accepted:
                raise RuntimeError(f"the replay refused a bench episode: {chunk.episode_id}")
    return 5 + count


def inprocess_updates_per_s(spec: RobotSpec, directory: str, preset: str,
                            seconds: float) -> tuple[float, float]:
    """(updates/s, seconds per agent.train) of the agent on batches sampled in this process,
    as the learner takes them."""
    import threading

    import torch

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.runtime.agent import Agent
    from myoe_agent.core.runtime.demo_mix import demo_rows
    from myoe_agent.core.runtime.update_batches import ReplayBatches

    torch.set_num_threads(1)
    service = ReplayService(spec, directory, ReplayConfig(samples_per_insert=0))
    agent = Agent(load_config(preset, overrides=OVERRIDES), spec)

    def sample(table: str, n: int, wait: float, cancel: threading.Event):
        result = service.sample(table, n, agent.sequence_length, wait)
        return (result.sequences.columns, "") if result.ready else (None, result.message)

    runtime = agent.config.runtime
    batches = ReplayBatches(sample, agent.batch_size,
                            demo_rows(agent.batch_size, runtime.demo_fraction), True)
    never = threading.Event()

    def update() -> float:
        got = batches.update(never)
        start = time.perf_counter()
        agent.train(got.main, got.positive)
        return time.perf_counter() - start

    for _ in range(WARMUP_UPDATES):
        update()
    done, training, start = 0, 0.0, time.perf_counter()
    while time.perf_counter() - start < seconds or done < 3:
        training += update()
        done += 1
    return done / (time.perf_counter() - start), training / done


def graph_updates_per_s(spec_file: str, directory: str, preset: str, depth: int,
                        seconds: float) -> tuple[float, float, float]:
    """(updates/s, share of the window spent waiting for batches, seconds per agent.train) of
    a learner process that samples a replay_server process on `directory`, with
    `prefetch_depth` = depth."""
    import rclpy
    from myoe_msgs.srv import Stats
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from myoe_agent.tools import launch

    tmp = tempfile.TemporaryDirectory(prefix="myoe-bench-learner-")
    graph = launch.Graph({
        "run_dir": tmp.name, "robot": {"parameters": {}},
        "agent": {"preset": preset, "config_overrides": json.dumps(OVERRIDES)},
        "replay_server": {"parameters": {"directory": directory, "spec_file": spec_file,
                                         "samples_per_insert": 0.0}},
        "learner": {"parameters": {"spec_file": spec_file, "prefetch_depth": depth,
                                   "checkpoint_every_s": 3600.0, "tensorboard": False}}},
        log_dir=Path(tmp.name) / "logs")
    graph.nodes = [n for n in graph.nodes if n.name in ("replay_server", "learner")]
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_learner", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    client = node.create_client(Stats, "/learner/stats")

    def stats() -> tuple[float, dict[str, float]]:
        future = client.call_async(Stats.Request())
        executor.spin_until_future_complete(future, timeout_sec=10.0)
        if future.result() is None:
            raise RuntimeError("the learner's stats service did not answer")
        return time.perf_counter(), dict(zip(future.result().keys, future.result().values))

    graph.start()
    try:
        if not client.wait_for_service(timeout_sec=120.0):
            raise RuntimeError("the learner did not come up within 120 s")
        deadline = time.monotonic() + 300.0
        while stats()[1]["updates"] < WARMUP_UPDATES:
            failed = graph.poll_failure()
            if failed:
                raise RuntimeError(f"{failed.name} died: {failed.log_tail()}")
            if time.monotonic() > deadline:
                raise RuntimeError("the learner made no updates within 300 s")
            time.sleep(0.5)
        (t0, first), last = stats(), None
        while True:
            time.sleep(1.0)
            t1, last = stats()
            if t1 - t0 >= seconds and last["updates"] - first["updates"] >= 3:
                break
    finally:
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        tmp.cleanup()
    updates = last["updates"] - first["updates"]
    waited = (last["batch_wait_s"] - first["batch_wait_s"]) / (t1 - t0)
    return updates / (t1 - t0), waited, (last["train_s"] - first["train_s"]) / updates


def run(say: Callable[[str], None], preset: str = "cpu", seconds: float = 30.0,
        depths: tuple[int, ...] = (0, 2), rounds: int = 1, steps: int = 20_000,
        episode_steps: int = 150) -> dict[int, list[float]]:
    """Measure and `say` the lines: `rounds` times the graph rows (one per depth) between two
    baselines, each row with its ratio to the mean of those two; then, over several rounds, the
    median ratio per depth. Returns the ratios per depth."""
    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.model.precision import cpu_model

    spec = bench_spec(preset)  # bench_agent's robot, as the docstring says
    r = load_config(preset, overrides=OVERRIDES).runtime
    ratios: dict[int, list[float]] = {depth: [] for depth in depths}
    with tempfile.TemporaryDirectory(prefix="myoe-bench-learner-replay-") as tmp:
        directory = str(Path(tmp) / "replay")
        episodes = fill_replay(spec, directory, steps, episode_steps)
        spec_file = str(Path(tmp) / "spec.json")
        Path(spec_file).write_text(json.dumps(spec.to_dict()))
        cams = f", {len(spec.camera_names)} 64x64 camera" if spec.camera_names else ""
        say(f"learner, preset {preset}{cams}: batch {r.batch_size} x {r.sequence_length}, demo "
            f"fraction {r.demo_fraction:g}, a positive batch per update ({r.positive_update}); "
            f"replay of {episodes} episodes of {episode_steps} steps (5 expert), ratio off; "
            f"1 torch thread; CPU {cpu_model()}, {os.cpu_count()} cores; {seconds:g} s windows")
        before, line = _baseline(spec, directory, preset, seconds)
        say(line)
        for _ in range(rounds):
            rows = [(depth, *graph_updates_per_s(spec_file, directory, preset, depth, seconds),
                     _load()) for depth in depths]
            after, line = _baseline(spec, directory, preset, seconds)
            for depth, rate, waited, train_s, load in rows:
                ratio = rate / ((before + after) / 2)
                ratios[depth].append(ratio)
                what = "sampled between updates" if depth == 0 else "prefetched"
                say(f"graph, prefetch_depth {depth} ({what}): {rate:6.2f} updates/s, waiting "
                    f"for data {100 * waited:3.0f}%, train {1e3 * train_s:4.0f} ms/update   "
                    f"ratio {ratio:.2f}  (target 0.90)  [load {load}]")
            say(line)
            before = after
    if rounds > 1:
        say("median ratio over the rounds: " + ", ".join(
            f"prefetch_depth {d} {np.median(v):.2f} ({min(v):.2f}-{max(v):.2f})"
            for d, v in ratios.items()))
    return ratios


def _baseline(spec: RobotSpec, directory: str, preset: str,
              seconds: float) -> tuple[float, str]:
    rate, train_s = inprocess_updates_per_s(spec, directory, preset, seconds)
    return rate, (f"in-process batches (baseline):  {rate:6.2f} updates/s, train "
                  f"{1e3 * train_s:4.0f} ms/update  [load {_load()}]")


def _load() -> str:
    """The 1-minute load average: on a shared machine the figures move with it."""
    return f"{os.getloadavg()[0]:.1f}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--seconds", type=float, default=30.0, help="each measuring window")
    parser.add_argument("--depths", type=int, nargs="+", default=[0, 2],
                        help="the learner's prefetch_depth in each graph row")
    parser.add_argument("--rounds", type=int, default=1, help="graph rows between baselines, "
                        "this many times (a median ratio over them)")
    parser.add_argument("--steps", type=int, default=20_000, help="replay steps")
    parser.add_argument("--episode-steps", type=int, default=150)
    parser.add_argument("--out", help="also write the figures to this file")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    from myoe_robot_interface.ros_domain import claim_domain_id

    claim_domain_id()  # no other graph's learner answers our stats calls
    lines: list[str] = []

    def say(line: str) -> None:
        lines.append(line)
        print(line, flush=True)

    run(say, args.preset, args.seconds, tuple(args.depths), args.rounds, args.steps,
        args.episode_steps)
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
