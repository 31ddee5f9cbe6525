"""The replay_server node over real DDS: chunks in through replay/insert, batches out of
replay/sample, replay/stats, bad chunks refused and counted, a sample that waits while an insert
is served, the spec from a robot's get_spec, and a restart that restores the contents."""

import json
import threading

import numpy as np
from myoe_msgs.srv import GetSpec, InsertChunk, Sample, Stats
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter

from myoe_agent import tensor_conversions
from myoe_agent.core.data.labels import preference_labels
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_lab.bench_replay import bench_spec, chunks_of, synthetic_episode
from myoe_robot_interface import conversions

SPEC = bench_spec(state_dim=3, action_dim=2, cameras=1, size=8)


class Spinning:
    """A replay node spun by a MultiThreadedExecutor of its own, in a thread."""

    def __init__(self, ros, **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        self.node = ReplayServerNode(context=ros.context, parameter_overrides=overrides)
        self.executor = MultiThreadedExecutor(num_threads=4, context=ros.context)
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def stop(self):
        self.executor.shutdown(timeout_sec=5.0)
        self.thread.join(5.0)
        self.node.destroy_node()


def chunk_msg(columns, episode_id, index, final, **kwargs):
    return tensor_conversions.episode_to_chunk(columns, source="actor", episode_id=episode_id,
                                        chunk_index=index, is_final=final, **kwargs)


def send_episode(ros, client, ep, episode_id, chunk_length=0, **kwargs):
    answers = []
    for chunk in chunks_of(ep, "actor", episode_id, chunk_length):
        msg = chunk_msg(chunk.columns, episode_id, chunk.chunk_index, chunk.is_final, **kwargs)
        answers.append(ros.call(client, InsertChunk.Request(chunk=msg)))
    return answers


def stats(ros, client):
    answer = ros.call(client, Stats.Request())
    return dict(zip(answer.keys, answer.values))


def test_insert_sample_stats_and_restart_over_dds(ros, tmp_path):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC.to_dict()))
    params = dict(directory=str(tmp_path / "replay"), spec_file=str(spec_file),
                  samples_per_insert=0.0, min_size_to_sample=1)
    server = Spinning(ros, **params)
    client = ros.node("learner_stub")
    insert = client.create_client(InsertChunk, "replay/insert")
    sample = client.create_client(Sample, "replay/sample")
    stat = client.create_client(Stats, "replay/stats")
    rng = np.random.default_rng(0)

    success = synthetic_episode(SPEC, 20, rng, success_at=12, marker=1)
    failed = synthetic_episode(SPEC, 15, rng, marker=2)
    expert = synthetic_episode(SPEC, 6, rng, marker=3)
    for ep in (success, failed, expert):
        ep["state"][:, 1] = np.arange(len(ep["state"]))
    assert all(a.accepted for a in send_episode(ros, insert, success, 1, chunk_length=8))
    assert all(a.accepted for a in send_episode(ros, insert, failed, 2))
    answers = send_episode(ros, insert, expert, 3, is_expert=True)
    assert answers[-1].accepted and answers[-1].stored_steps == 41
    assert send_episode(ros, insert, failed, 4, mode="eval")[-1].accepted

    bad = dict(failed, reward=failed["reward"].copy())
    bad["reward"][3] = np.nan
    refused = send_episode(ros, insert, bad, 5)[-1]
    assert not refused.accepted and "NaN" in refused.message
    garbled = chunk_msg(failed, 6, 0, True)
    garbled.columns[0].shape = [999]
    refused = ros.call(insert, InsertChunk.Request(chunk=garbled))
    assert not refused.accepted and "bytes for shape" in refused.message

    answer = ros.call(sample, Sample.Request(table="main", batch_size=64, sequence_length=5))
    assert answer.ready, answer.message
    batch = tensor_conversions.tensors_to_arrays(answer.batch.tensors)
    assert batch["image/cam0"].shape == (64, 5, 8, 8, 3) and batch["valid"][:, :5].any()
    marker = batch["state"][:, 0, 0]
    assert set(marker[batch["valid"][:, 0]].tolist()) == {1.0, 2.0, 3.0}
    np.testing.assert_array_equal(batch["is_expert"][:, 0], marker == 3)
    labels = {1.0: preference_labels(np.arange(20) >= 12, False),
              2.0: preference_labels(np.zeros(15, bool), False)}
    for i in np.flatnonzero(marker != 3):
        start = int(batch["state"][i, 0, 1])  # state[:, 1] holds the row index
        np.testing.assert_array_equal(batch["rho"][i], labels[marker[i]][start:start + 5])
        np.testing.assert_array_equal(batch["has_succeeded"][i],
                                      (marker[i] == 1) & (np.arange(start, start + 5) >= 12))

    answer = ros.call(sample, Sample.Request(table="positive", batch_size=64,
                                                sequence_length=10))
    positive = tensor_conversions.tensors_to_arrays(answer.batch.tensors)
    assert answer.ready and set(positive["state"][:, 0, 0].tolist()) <= {1.0, 3.0}
    short = positive["state"][:, 0, 0] == 3  # the 6-step expert episode is padded
    assert short.any() and positive["valid"][~short].all()
    np.testing.assert_array_equal(positive["valid"][short], [[1] * 6 + [0] * 4] * short.sum())

    before = stats(ros, stat)
    expected = dict(episodes=3, steps=41, positive_episodes=2, expert_episodes=1, inserts=5,
                    rejected_chunks=2, eval_episodes_dropped=1, samples=1, positive_samples=1)
    assert {k: before[k] for k in expected} == expected
    assert before["bytes_on_disk"] > 0
    old = {name: [table.episode(k) for k in table.keys()]
           for name, table in server.node.service.tables.items()}
    server.stop()

    server = Spinning(ros, **params)  # a restarted server on the same directory
    after = stats(ros, stat)
    for key in ("episodes", "steps", "positive_episodes", "expert_episodes", "bytes_on_disk"):
        assert after[key] == before[key], key
    for name, table in server.node.service.tables.items():
        episodes = [table.episode(k) for k in table.keys()]
        assert len(episodes) == len(old[name])
        for a, b in zip(old[name], episodes):
            for column in a:
                np.testing.assert_array_equal(a[column], b[column])
    server.stop()


def test_spec_from_the_robot_and_a_sample_waits_while_inserts_are_served(ros, tmp_path):
    robot = ros.node("robot", namespace="a0")
    robot.create_service(GetSpec, "get_spec", lambda request, response: setattr(
        response, "spec", conversions.spec_to_msg(SPEC)) or response)
    server = Spinning(ros, directory=str(tmp_path / "replay"), robot_namespace="/a0",
                      samples_per_insert=1.0, error_buffer=0.0, min_size_to_sample=1)
    client = ros.node("actor_stub")
    insert = client.create_client(InsertChunk, "replay/insert")
    sample = client.create_client(Sample, "replay/sample")
    try:
        ros.spin_until(insert.service_is_ready, 20, "replay/insert to appear")
        early = ros.call(sample, Sample.Request(table="main", batch_size=1, sequence_length=4))
        assert not early.ready and "sampling starts at 1" in early.message
        rng = np.random.default_rng(1)
        send_episode(ros, insert, synthetic_episode(SPEC, 8, rng), 1)
        first = ros.call(sample, Sample.Request(table="main", batch_size=2, sequence_length=4))
        assert first.ready  # 8 steps inserted, 8 sampled: the limiter holds now
        waiting = sample.call_async(Sample.Request(table="main", batch_size=2,
                                                   sequence_length=4, timeout_s=8.0))
        ros.spin_for(0.3)
        assert not waiting.done()
        answers = send_episode(ros, insert, synthetic_episode(SPEC, 8, rng), 2)
        assert answers[-1].accepted  # served while the sample waits
        ros.spin_until(waiting.done, 8, "the waiting sample")
        assert waiting.result().ready
    finally:
        server.stop()


def test_a_server_that_cannot_start_says_why(ros, tmp_path):
    other = bench_spec(state_dim=5, action_dim=2, cameras=0)
    for spec, name in ((SPEC, "a.json"), (other, "b.json")):
        (tmp_path / name).write_text(json.dumps(spec.to_dict()))
    first = Spinning(ros, directory=str(tmp_path / "replay"), spec_file=str(tmp_path / "a.json"))
    first.stop()
    second = Spinning(ros, directory=str(tmp_path / "replay"),
                      spec_file=str(tmp_path / "b.json"))
    try:
        assert second.node.finished.done() and second.node.finished.result() is False
        assert "another directory" in second.node.failed
    finally:
        second.stop()
