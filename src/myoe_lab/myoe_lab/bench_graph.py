"""Benchmark of the closed loop: env steps/s through the ROS graph against a plain in-process
loop with the same policy and simulator, for N = 1, 2, 4 environments per sim bridge (batched:
one ObservationBatch, one forward pass, one ActionBatch per step of the N), and the actor's
latency per batch.

  ./myoe run myoe_lab bench_graph [--seconds 30] [--preset cpu] [--envs 1 2 4] [--out FILE]

Both loops run the same agent preset (eval mode, deterministic) on the same simulator and
episode length, one right after the other in the same run at each N, so the ratios are fair on
a noisy machine: graph / in-process at equal N, and N / 1 through the graph and in-process.
The graph loop is the real one: sim_bridge and actor as separate processes over DDS. The
in-process loop steps the same N envs (myoe_sim_bridge.env_batch, as the bridge does) and acts
on their N rows in one agent.act. With the bridge's `groups` G > 1 (`--groups`) the graph
steps the N envs in G groups, each its own batch and forward pass, so the simulator steps one
group while the actor acts on another; the in-process loop stays one serial loop over all N.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np

from myoe_robot_interface.ros_domain import claim_domain_id

WARMUP_TIMEOUT_S = 120.0  # a graph that has not stepped by then is stuck, not slow


def inprocess_steps_per_s(robot: str, task: str, preset: str, steps: int,
                          episode_steps: int, num_envs: int = 1) -> float:
    """Env steps/s of one process stepping `num_envs` envs (a batch of them, one for N = 1)
    and acting on them through the graph actor's loop (eval mode, nothing stored)."""
    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.loops.actor_loop import ActorSettings
    from myoe_agent.core.loops.local_runner import BatchRunner
    from myoe_agent.core.runtime.agent import Agent
    from myoe_sim_bridge.env_batch import EnvBatch
    from myoe_sim_bridge.envs.registry import make_env

    envs = EnvBatch([make_env(robot, task, seed=EnvBatch.env_seed(0, i, num_envs),
                              max_episode_steps=episode_steps) for i in range(num_envs)])
    agent = Agent(load_config(preset), envs.spec)
    runner = BatchRunner(envs, agent, ActorSettings(mode="eval", wait_for_weights=False),
                         seed=0)
    start = time.perf_counter()
    done = runner.run(steps)
    elapsed = time.perf_counter() - start
    envs.close()
    return done / elapsed


def graph_env_steps_per_s(num_actors: int, robot: str, task: str, preset: str, seconds: float,
                          episode_steps: int, node_env: dict[str, str] | None = None,
                          num_envs: int = 1, groups: int = 1) -> GraphRate:
    """Sum over actors of env steps/s: `num_actors` sim_bridge + actor pairs (eval mode, no
    learner or replay server; each bridge stepping `num_envs` envs in `groups` groups) started
    as bringup starts them (with `node_env` added to their environment), counted over a window
    after warm-up, polled every second."""
    import tempfile

    import rclpy
    from myoe_msgs.srv import Stats
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from myoe_agent.tools import launch

    logs = tempfile.TemporaryDirectory(prefix="myoe-bench-")
    graph = launch.Graph({
        "num_actors": num_actors, "num_envs": num_envs, "agent": {"preset": preset},
        "robot": {"parameters": {"robot": robot, "task": task, "seed": 0,
                                 "max_episode_steps": episode_steps,
                                 **({"groups": groups} if groups > 1 else {})}},
        # no learner here: the actor acts with its own initial weights instead of waiting
        "actor": {"parameters": {"mode": "eval", "wait_for_weights": False}}},
        log_dir=Path(logs.name))
    graph.nodes = [n for n in graph.nodes if "/" in n.name]  # a<i>/robot, a<i>/actor
    context = Context()
    rclpy.init(context=context)
    node = rclpy.create_node("bench_actors", context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    clients = [node.create_client(Stats, f"/a{i}/actor/stats") for i in range(num_actors)]

    def total_steps() -> tuple[float, float]:
        steps = 0.0
        for client in clients:
            future = client.call_async(Stats.Request())
            executor.spin_until_future_complete(future, timeout_sec=10.0)
            if future.result() is None:
                raise RuntimeError("an actor's stats service did not answer")
            steps += dict(zip(future.result().keys, future.result().values))["env_steps"]
        return time.perf_counter(), steps

    start_with_env(graph, node_env or {})
    try:
        for client in clients:
            if not client.wait_for_service(timeout_sec=120.0):
                raise RuntimeError("an actor did not come up within 120 s")
        deadline = time.monotonic() + WARMUP_TIMEOUT_S
        while total_steps()[1] < 50 * num_actors * num_envs:
            if graph.poll_failure():
                raise RuntimeError(f"{graph.poll_failure().name} died")
            if time.monotonic() > deadline:
                raise RuntimeError(f"the actors made no 50 env steps within "
                                   f"{WARMUP_TIMEOUT_S:g} s of coming up")
            time.sleep(0.5)
        points = [total_steps()]
        while points[-1][0] - points[0][0] < seconds:
            time.sleep(1.0)
            points.append(total_steps())
    finally:
        graph.stop()
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        logs.cleanup()
    return GraphRate.from_points(points)


def start_with_env(graph, extra: dict[str, str]) -> None:
    """Start the graph's processes with `extra` added to the environment they inherit."""
    saved = dict(os.environ)
    os.environ.update(extra)
    try:
        graph.start()
    finally:
        os.environ.clear()
        os.environ.update(saved)


@dataclasses.dataclass
class GraphRate:
    """Env steps/s over a window: the mean, the median of its 1-s intervals, and how many
    seconds the loop ran below a quarter of its fastest second (stalls)."""

    mean: float
    median: float
    stalled_s: float

    @classmethod
    def from_points(cls, points: list[tuple[float, float]]) -> GraphRate:
        (t0, s0), (t1, s1) = points[0], points[-1]
        spans = [(b[0] - a[0], (b[1] - a[1]) / (b[0] - a[0])) for a, b in zip(points, points[1:])]
        rates = [rate for _, rate in spans]
        stalled = sum(dt for dt, rate in spans if rate < 0.25 * max(rates))
        median = float(np.median(rates))
        return cls((s1 - s0) / (t1 - t0), median, stalled)

    def text(self) -> str:
        return (f"{self.mean:8.1f} env steps/s (1-s median {self.median:6.1f}; "
                f"{self.stalled_s:4.1f} s stalled)")


def act_latency_ms(preset: str, cameras: tuple[str, ...], calls: int,
                   num_envs: int = 1) -> tuple[float, float]:
    """p50/p99 of one observation -> action, or of one batch of `num_envs` observations -> N
    actions: message decode plus agent.act (B = num_envs)."""
    from builtin_interfaces.msg import Time

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.loops.actor_loop import acting_batch
    from myoe_agent.core.runtime.agent import Agent
    from myoe_robot_interface import conversions
    from myoe_robot_interface.spec import RobotSpec

    spec = RobotSpec(robot="bench", task="bench", state_dim=39, action_dim=4,
                     action_low=(-1.0,) * 4, action_high=(1.0,) * 4, camera_names=cameras)
    agent = Agent(load_config(preset), spec)
    rng = np.random.default_rng(0)
    msg = conversions.make_observation(
        {"state": rng.normal(size=39), "images": {c: rng.integers(0, 255, (64, 64, 3),
                                                                   dtype=np.uint8)
                                                  for c in cameras}},
        episode_id=0, step=0, stamp=Time())
    state, times = None, []
    for i in range(calls + 20):
        start = time.perf_counter()
        rows = [conversions.observation_to_arrays(msg) for _ in range(num_envs)]
        batch = acting_batch(spec, rows)
        batch["is_first"] = np.full(num_envs, i == 0)
        _, state = agent.act(batch, state, "train")
        if i >= 20:
            times.append((time.perf_counter() - start) * 1e3)
    return float(np.percentile(times, 50)), float(np.percentile(times, 99))


def closed_loop_rows(say: Callable[[str], None], robot: str, task: str, preset: str,
                     seconds: float, episode_steps: int, envs: Sequence[int] = (1, 2, 4),
                     load: Callable[[], str] = lambda: "",
                     node_env: dict[str, str] | None = None,
                     groups: Sequence[int] = (1,)) -> dict[tuple[int, int], tuple[float, float]]:
    """At each N of `envs`: env steps/s through the graph (its nodes' environment plus
    `node_env`) with the bridge stepping in each of `groups` that divides N (1: the whole
    batch at once), then in-process right after (the same number of steps, one serial loop),
    and each graph row's ratio to it; then the N / first-N ratios. Returns {(N, groups):
    (graph, in-process)}."""
    import torch

    rates: dict[tuple[int, int], tuple[float, float]] = {}
    for n in envs:
        rows = {g: graph_env_steps_per_s(1, robot, task, preset, seconds, episode_steps,
                                         node_env, num_envs=n, groups=g)
                for g in groups if n % g == 0}
        torch.set_num_threads(1)  # one process stepping and acting, as the graph's actor
        most = max(r.mean for r in rows.values())
        local = inprocess_steps_per_s(robot, task, preset, max(500, int(most * seconds)),
                                      episode_steps, n)
        for g, graph in rows.items():
            rates[(n, g)] = (graph.mean, local)
            say(f"{_label(n, g) + ':':<15} in-process {local:8.1f} env steps/s;  ROS graph "
                f"{graph.text()}   graph/in-process {graph.mean / local:.2f}  (target 0.90)"
                f"{load()}")
    base = (envs[0], 1)
    for n, g in rates:
        if (n, g) == base:
            continue
        graph, local = rates[(n, g)]
        say(f"{_label(n, g)} / N={base[0]}: graph {graph / rates[base][0]:.2f}  (target "
            f"2.00 at N=4)   in-process {local / rates[base][1]:.2f}")
    return rates


def _label(num_envs: int, groups: int) -> str:
    return f"N={num_envs}" + (f", {groups} groups" if groups > 1 else "")


def latency_rows(say: Callable[[str], None], preset: str, cameras: tuple[str, ...],
                 calls: int, envs: Sequence[int] = (1, 2, 4)) -> None:
    """The actor's latency per batch (decode + one agent.act) at each N."""
    what = "64x64 image" if cameras else "state"
    for n in envs:
        p50, p99 = act_latency_ms(preset, cameras, calls, n)
        say(f"{preset:<10} {what:<12} N={n}: p50 {p50:7.2f} ms   p99 {p99:7.2f} ms per batch "
            f"({p50 / n:6.2f} ms per env at p50)")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="metaworld")
    parser.add_argument("--task", default="button-press-v3")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--pixel-preset", default="pixels_cpu")
    parser.add_argument("--seconds", type=float, default=30.0, help="graph measuring window")
    parser.add_argument("--episode-steps", type=int, default=150)
    parser.add_argument("--calls", type=int, default=500, help="latency samples")
    parser.add_argument("--envs", type=int, nargs="+", default=[1, 2, 4],
                        help="environments per sim bridge, one row each")
    parser.add_argument("--groups", type=int, nargs="+", default=[1, 2],
                        help="the bridge's groups (sim_bridge parameter), a graph row each "
                             "where they divide N")
    parser.add_argument("--out", help="also write the figures to this file")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    claim_domain_id()  # no other graph on this machine may join the measured one
    import torch

    from myoe_agent.core.model.precision import cpu_description

    torch.set_num_threads(1)  # the actor node is one process on one core in the graph too
    lines = [f"bench_graph: {args.robot} {args.task}, preset {args.preset}, "
             f"{os.cpu_count()} CPUs ({cpu_description()}), torch {torch.__version__}, "
             f"episodes of {args.episode_steps} steps, {args.seconds:g} s windows"]

    def say(line: str) -> None:
        lines.append(line)
        print(line, flush=True)

    def load() -> str:
        return "  [load " + ", ".join(f"{v:.1f}" for v in os.getloadavg()) + "]"

    print(lines[0], flush=True)
    say("actor latency per batch (message decode + agent.act, 1 thread):" + load())
    latency_rows(say, args.preset, (), args.calls, args.envs)
    latency_rows(say, args.pixel_preset, ("front",), args.calls, args.envs)
    say("closed loop, eval mode, 1 sim bridge + 1 actor, N envs per bridge:" + load())
    closed_loop_rows(say, args.robot, args.task, args.preset, args.seconds, args.episode_steps,
                     args.envs, load, groups=args.groups)
    say("the same, the graph's nodes with OMP_NUM_THREADS=1 (no idle OpenMP threads spinning "
        "beside the other node):" + load())
    closed_loop_rows(say, args.robot, args.task, args.preset, args.seconds, args.episode_steps,
                     args.envs, load, {"OMP_NUM_THREADS": "1"}, args.groups)
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
