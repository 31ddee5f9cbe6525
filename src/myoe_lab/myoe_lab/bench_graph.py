"""Benchmark of the closed loop: env steps/s through the ROS graph against a plain in-process
loop with the same policy and simulator, and the actor's inference latency per observation.

  ./myoe run myoe_lab bench_graph [--seconds 30] [--preset cpu] [--out docs/bench_graph.txt]

Both loops run the same agent preset (eval mode, deterministic) on the same simulator and
episode length, one after the other in the same run, so the ratio is fair on a noisy machine.
The graph loop is the real one: sim_bridge and actor as separate processes over DDS.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import time
from pathlib import Path

import numpy as np

from myoe_robot_interface.env_api import observation_row
from myoe_robot_interface.ros_domain import claim_domain_id


def inprocess_steps_per_s(robot: str, task: str, preset: str, steps: int,
                          episode_steps: int) -> float:
    from myoe_agent.core.agent import Agent
    from myoe_agent.core.config import load_config
    from myoe_sim_bridge.envs.registry import make_env

    env = make_env(robot, task, seed=0, max_episode_steps=episode_steps)
    agent = Agent(load_config(preset), env.spec)
    keys = env.spec.observation_shapes()
    done, state, obs = 0, None, env.reset(seed=0)
    start = time.perf_counter()
    while done < steps:
        row = observation_row(obs)
        batch = {k: np.asarray(row[k])[None] for k in keys}
        batch["is_first"] = np.array([obs["is_first"]])
        action, state = agent.act(batch, state, "eval")
        obs = env.step(action[0])
        done += 1
        if obs["is_last"]:
            obs, state = env.reset(), None
    elapsed = time.perf_counter() - start
    env.close()
    return steps / elapsed


def graph_env_steps_per_s(num_actors: int, robot: str, task: str, preset: str, seconds: float,
                          episode_steps: int,
                          node_env: dict[str, str] | None = None) -> GraphRate:
    """Sum over actors of env steps/s: `num_actors` sim_bridge + actor pairs (eval mode, no
    learner or replay server) started as bringup starts them (with `node_env` added to their
    environment), counted over a window after warm-up, polled every second."""
    import tempfile

    import rclpy
    from myoe_msgs.srv import Stats
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    from myoe_agent.tools import launch

    logs = tempfile.TemporaryDirectory(prefix="myoe-bench-")
    graph = launch.Graph({
        "num_actors": num_actors, "agent": {"preset": preset},
        "robot": {"parameters": {"robot": robot, "task": task, "seed": 0,
                                 "max_episode_steps": episode_steps}},
        "actor": {"parameters": {"mode": "eval"}}}, log_dir=Path(logs.name))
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
        while total_steps()[1] < 50 * num_actors:
            if graph.poll_failure():
                raise RuntimeError(f"{graph.poll_failure().name} died")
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


def act_latency_ms(preset: str, cameras: tuple[str, ...], calls: int) -> tuple[float, float]:
    """p50/p99 of one observation -> action: message decode plus agent.act (B=1)."""
    from builtin_interfaces.msg import Time

    from myoe_agent.core.agent import Agent
    from myoe_agent.core.config import load_config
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
        row = conversions.observation_to_arrays(msg)
        batch = {k: row[k][None] for k in spec.observation_shapes()}
        batch["is_first"] = np.array([i == 0])
        _, state = agent.act(batch, state, "train")
        if i >= 20:
            times.append((time.perf_counter() - start) * 1e3)
    return float(np.percentile(times, 50)), float(np.percentile(times, 99))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="metaworld")
    parser.add_argument("--task", default="button-press-v3")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--pixel-preset", default="pixels_cpu")
    parser.add_argument("--seconds", type=float, default=30.0, help="graph measuring window")
    parser.add_argument("--episode-steps", type=int, default=150)
    parser.add_argument("--calls", type=int, default=500, help="latency samples")
    parser.add_argument("--out", help="also write the figures to this file")
    args = parser.parse_args(argv)
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    claim_domain_id()  # no other graph on this machine may join the measured one
    import torch

    torch.set_num_threads(1)  # the actor node is one process on one core in the graph too
    lines = [f"bench_graph: {args.robot} {args.task}, preset {args.preset}, "
             f"{os.cpu_count()} CPUs, torch {torch.__version__}"]

    def say(line: str) -> None:
        lines.append(line)
        print(line, flush=True)

    print(lines[0], flush=True)
    p50, p99 = act_latency_ms(args.preset, (), args.calls)
    say(f"actor latency, state obs ({args.preset}):        p50 {p50:6.2f} ms  p99 {p99:6.2f} ms"
        "  (target 2 ms)")
    p50, p99 = act_latency_ms(args.pixel_preset, ("front",), args.calls)
    say(f"actor latency, 64x64 image ({args.pixel_preset}): p50 {p50:6.2f} ms  p99 "
        f"{p99:6.2f} ms  (target 10 ms)")
    rate = graph_env_steps_per_s(1, args.robot, args.task, args.preset, args.seconds,
                                 args.episode_steps)
    graph = rate.mean
    local_steps = max(200, int(graph * args.seconds))
    local = inprocess_steps_per_s(args.robot, args.task, args.preset, local_steps,
                                  args.episode_steps)
    say(f"closed loop, in-process:   {local:8.1f} env steps/s")
    say(f"closed loop, ROS graph:    {rate.text()}")
    say(f"ratio graph / in-process:  {graph / local:8.2f}  (target 0.90)")
    if args.out:
        Path(args.out).write_text("\n".join(lines) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
