"""Replay benchmark: insert and sample throughput, and memory per million stored steps.

  ./myoe exec python -m myoe_lab.bench_replay [--steps 20000] [--cameras 1]

Inserts synthetic episodes (Meta-World sized by default: 39-d state, 4-d action, one 64x64
camera) through ReplayService.insert, so the figure includes the checks, labelling and the
durable (fsync) write; then into a bare table (memory only); then samples batches of B x T.
Memory is given two ways: the bytes one stored row takes (exact), and the growth of the
process's resident memory while the bare table filled, both scaled to 1e6 steps.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import psutil

from myoe_agent.core.data.episode import Episode, column_dtype, column_shapes
from myoe_agent.core.data.labels import label_episode
from myoe_agent.core.replay.chunks import Chunk
from myoe_agent.core.replay.columns import row_bytes
from myoe_agent.core.replay.sampler import sample_sequences
from myoe_agent.core.replay.server import ReplayConfig, ReplayService, replay_layout
from myoe_agent.core.replay.table import Table
from myoe_robot_interface.spec import RobotSpec


def bench_spec(state_dim: int = 39, action_dim: int = 4, cameras: int = 1,
               size: int = 64) -> RobotSpec:
    """A robot spec of Meta-World's sizes (or another)."""
    return RobotSpec(robot="bench", task="bench", state_dim=state_dim, action_dim=action_dim,
                     action_low=(-1.0,) * action_dim, action_high=(1.0,) * action_dim,
                     camera_names=tuple(f"cam{i}" for i in range(cameras)),
                     image_height=size, image_width=size)


def synthetic_episode(spec: RobotSpec, steps: int, rng: np.random.Generator,
                      success_at: int | None = None, marker: float = 0.0) -> Episode:
    """An unlabelled complete episode of `steps` rows with random contents; state[:, 0] is
    `marker` (to recognise the episode) and success is on from row `success_at`."""
    episode: Episode = {}
    for key, shape in column_shapes(spec).items():
        dtype = column_dtype(key)
        if dtype == np.uint8:
            episode[key] = rng.integers(0, 256, (steps,) + shape, dtype=np.uint8)
        elif dtype == np.bool_:
            episode[key] = np.zeros((steps,) + shape, bool)
        else:
            episode[key] = rng.uniform(-1, 1, (steps,) + shape).astype(dtype)
    if "state" in episode:
        episode["state"][:, 0] = marker
    episode["action"][-1] = 0.0
    episode["reward"][:] = -1.0
    episode["reward"][0] = 0.0
    if success_at is not None:
        episode["success"][success_at:] = True
        episode["reward"][max(success_at, 1):] = 0.0
    episode["is_first"][0] = True
    episode["is_last"][-1] = True
    return episode


def chunks_of(episode: Episode, source: str, episode_id: int, chunk_length: int = 0,
              is_expert: bool = False, mode: str = "train") -> list[Chunk]:
    """An episode split as an actor sends it (chunk_length 0: one chunk)."""
    steps = len(episode["reward"])
    size = chunk_length or steps
    bounds = list(range(0, steps, size))
    return [Chunk({k: v[a:a + size] for k, v in episode.items()}, source, episode_id, i,
                  i == len(bounds) - 1, is_expert, mode) for i, a in enumerate(bounds)]


def _rate(count: float, seconds: float) -> float:
    return count / max(seconds, 1e-9)


def bench_service(spec: RobotSpec, steps: int, length: int, batch: int, seq: int,
                  parent: str | None = None) -> None:
    rng = np.random.default_rng(0)
    episodes = [synthetic_episode(spec, length, rng, success_at=length // 2 if i % 2 else None)
                for i in range(max(1, steps // length))]
    with tempfile.TemporaryDirectory(prefix="myoe-bench-replay-", dir=parent) as directory:
        service = ReplayService(spec, directory, ReplayConfig(capacity=steps + length,
                                                              samples_per_insert=0))
        start = time.perf_counter()
        for i, episode in enumerate(episodes):
            for chunk in chunks_of(episode, "bench", i):
                assert service.insert(chunk).accepted
        took = time.perf_counter() - start
        stats = service.stats()
        print(f"insert via ReplayService (checks, labels, fsync'd file): "
              f"{_rate(stats['inserted_steps'], took):,.0f} steps/s, "
              f"{_rate(len(episodes), took):,.1f} episodes/s of {length} steps; "
              f"{stats['bytes_on_disk'] / max(stats['steps'], 1):,.0f} bytes/step on disk")
        bench_sampling(service.tables["main"], batch, seq, "service main table")


def bench_table(spec: RobotSpec, steps: int, length: int, batch: int, seq: int) -> None:
    rng = np.random.default_rng(1)
    layout = replay_layout(spec)
    template = label_episode(synthetic_episode(spec, length, rng), False)
    process = psutil.Process()
    before = process.memory_info().rss
    table = Table("bench", layout, steps)
    start = time.perf_counter()
    for key in range(steps // length):
        table.add(key, template)
    took = time.perf_counter() - start
    grown = process.memory_info().rss - before
    stored = table.num_steps
    print(f"insert into a bare table (memory only): {_rate(stored, took):,.0f} steps/s")
    print(f"memory: {row_bytes(layout):,} bytes per stored step = "
          f"{row_bytes(layout) * 1e6 / 2 ** 30:.2f} GiB per 1e6 steps (exact); resident growth "
          f"{grown / max(stored, 1) * 1e6 / 2 ** 30:.2f} GiB per 1e6 steps "
          f"(measured over {stored:,} steps)")
    bench_sampling(table, batch, seq, "bare table")


def bench_sampling(table: Table, batch: int, seq: int, what: str, seconds: float = 2.0) -> None:
    rng = np.random.default_rng(2)
    count, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        sample_sequences(table, batch, seq, rng)
        count += 1
    took = time.perf_counter() - start
    print(f"sample {batch}x{seq} from the {what}: {_rate(count, took):,.1f} batches/s = "
          f"{_rate(count * batch * seq, took):,.0f} steps/s")


def _serve_in_thread(spec: RobotSpec, directory: str, capacity: int):
    """A replay_server node on `directory` spun by its own executor in a thread."""
    import json
    import threading

    from rclpy.executors import MultiThreadedExecutor
    from rclpy.parameter import Parameter

    from myoe_agent.nodes.replay_server import ReplayServerNode

    spec_file = f"{directory}/spec.json"
    with open(spec_file, "w") as f:
        json.dump(spec.to_dict(), f)
    overrides = [Parameter("directory", value=f"{directory}/replay"),
                 Parameter("spec_file", value=spec_file),
                 Parameter("samples_per_insert", value=0.0),
                 Parameter("capacity", value=capacity)]
    server = ReplayServerNode(parameter_overrides=overrides)
    executor = MultiThreadedExecutor(num_threads=4)
    executor.add_node(server)
    threading.Thread(target=executor.spin, daemon=True).start()
    return server, executor


def bench_ros(spec: RobotSpec, steps: int, length: int, batch: int, seq: int,
              parent: str | None = None, samples: int = 20) -> None:
    """The same through the node: InsertChunk and Sample calls over DDS on loopback."""
    import rclpy
    from myoe_msgs.srv import InsertChunk, Sample
    from rclpy.executors import SingleThreadedExecutor

    from myoe_agent import tensor_conversions

    episode = synthetic_episode(spec, length, np.random.default_rng(3), success_at=length // 2)
    count = max(1, steps // length)
    rclpy.init()
    with tempfile.TemporaryDirectory(prefix="myoe-bench-replay-", dir=parent) as directory:
        server, server_executor = _serve_in_thread(spec, directory, steps + length)
        client = rclpy.create_node("bench_replay_client")
        executor = SingleThreadedExecutor()
        executor.add_node(client)

        def call(cli, request):
            cli.wait_for_service(timeout_sec=10.0)
            future = cli.call_async(request)
            executor.spin_until_future_complete(future, timeout_sec=60.0)
            return future.result()

        insert = client.create_client(InsertChunk, "replay/insert")
        sample = client.create_client(Sample, "replay/sample")
        start = time.perf_counter()
        for i in range(count):
            msg = tensor_conversions.episode_to_chunk(episode, source="bench", episode_id=i,
                                               chunk_index=0, is_final=True)
            assert call(insert, InsertChunk.Request(chunk=msg)).accepted
        took = time.perf_counter() - start
        print(f"insert over DDS (whole {length}-step episodes): "
              f"{_rate(count * length, took):,.0f} steps/s, {_rate(count, took):,.1f} "
              "episodes/s")
        request = Sample.Request(table="main", batch_size=batch, sequence_length=seq)
        start = time.perf_counter()
        for _ in range(samples):
            answer = call(sample, request)
            assert answer.ready
            tensor_conversions.tensors_to_arrays(answer.batch.tensors)
        took = time.perf_counter() - start
        print(f"sample {batch}x{seq} over DDS (decoded): {_rate(samples, took):,.1f} "
              f"batches/s = {_rate(samples * batch * seq, took):,.0f} steps/s")
        server_executor.shutdown()
        server.destroy_node()
        client.destroy_node()
    rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20_000, help="steps to store")
    parser.add_argument("--episode-length", type=int, default=501, help="rows per episode")
    parser.add_argument("--cameras", type=int, default=1, help="64x64 cameras (0: state only)")
    parser.add_argument("--batch", type=int, default=16)
    parser.add_argument("--length", type=int, default=64, help="sequence length")
    parser.add_argument("--directory", default=None, help="where the replay files go (a "
                        "temporary directory inside it; default: the system's temp dir)")
    parser.add_argument("--ros", action="store_true", help="also through the replay_server "
                        "node's services over DDS (loopback)")
    args = parser.parse_args(argv)
    spec = bench_spec(cameras=args.cameras)
    print(f"replay benchmark: {args.steps:,} steps, episodes of {args.episode_length} rows, "
          f"{args.cameras} camera(s) of 64x64, state 39, action 4")
    bench_service(spec, args.steps, args.episode_length, args.batch, args.length,
                  args.directory)
    bench_table(spec, args.steps, args.episode_length, args.batch, args.length)
    if args.ros:
        bench_ros(spec, args.steps, args.episode_length, args.batch, args.length,
                  args.directory)


if __name__ == "__main__":
    main()
