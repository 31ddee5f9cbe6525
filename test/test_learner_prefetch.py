"""The learner node's prefetching over real DDS (learner + replay server in this process): with
prefetch_depth 2 the main batch of the next update is sampled while an update trains, and never
more than two ahead; with depth 0 each update's batches are sampled after the previous update
ended (the learner before prefetching); a stop or a context shutdown with a sample request in
flight ends both threads, leaves no request pending and still checkpoints.

Agent.train is replaced by a stand-in that counts, so what is under test is the node's sampling,
not learning. No duration is asserted: the waits are conditions with a deadline only to fail."""

from __future__ import annotations

import json
import threading
import time

import pytest
import rclpy
from rclpy.parameter import Parameter

from myoe_agent.core.runtime.agent import Agent
from myoe_agent.nodes.learner import LearnerNode
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_lab.expert_demos import prepare_demos

EPISODE_STEPS = 40
CONFIG = '{"runtime.pretrain_updates": 0, "runtime.demo_fraction": 0.25}'


def overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return prepare_demos("pointmass", "reach", tmp_path_factory.mktemp("demos"), count=5,
                         seed=0, max_episode_steps=EPISODE_STEPS)


@pytest.fixture
def spec_file(tmp_path):
    from myoe_sim_bridge.envs.registry import make_env

    env = make_env("pointmass", "reach", seed=0, max_episode_steps=EPISODE_STEPS)
    path = tmp_path / "spec.json"
    path.write_text(json.dumps(env.spec.to_dict()))
    env.close()
    return str(path)


def make_replay(ros, tmp_path, demos, spec_file, **values):
    settings = dict(directory=str(tmp_path / "replay"), demo_paths=[str(demos)],
                    spec_file=spec_file, min_size_to_sample=64, samples_per_insert=0.0,
                    max_sample_wait_s=0.05)  # the demos alone fill the main table enough
    settings.update(values)
    return ros.add(ReplayServerNode(context=ros.context,
                                    parameter_overrides=overrides(**settings)))


def make_learner(ros, tmp_path, spec_file, depth, max_updates=0):
    return ros.add(LearnerNode(context=ros.context, parameter_overrides=overrides(
        preset="tiny", config_overrides=CONFIG, run_dir=str(tmp_path / "learner"),
        spec_file=spec_file, prefetch_depth=depth, max_updates=max_updates,
        publish_every=1000, checkpoint_every_s=3600.0, tensorboard=False)))


def prefetch_threads():
    return [t for t in threading.enumerate() if t.name.startswith("prefetch")]


def assert_ended_cleanly(learner):
    assert learner._thread is None or not learner._thread.is_alive(), "training thread alive"
    assert not prefetch_threads(), "a prefetch thread outlived the learner's training"
    # rclpy's own table of requests sent and not answered: every one was answered or withdrawn
    assert not learner.cli_sample._pending_requests, "a sample request was left pending"
    assert learner.failed is None, learner.failed
    latest = learner.checkpoints.latest()
    assert latest is not None and latest.name == f"ckpt-{learner.agent.step:09d}"


@pytest.mark.parametrize("depth", [0, 2])
def test_the_next_updates_batches_are_sampled_while_one_trains(ros_mt, tmp_path, demos,
                                                               spec_file, monkeypatch, depth):
    ros = ros_mt
    replay = make_replay(ros, tmp_path, demos, spec_file)
    handed_out = lambda: replay.service.stats()["samples"]  # noqa: E731 - main batches
    updates = []  # (step, main batches handed out as it began, the next one came meanwhile)

    def train(agent, batch, positive=None):
        began = handed_out()
        came = None
        if depth:  # hold the update until the next update's main batch has been sampled
            end = time.monotonic() + 60.0
            while handed_out() < agent.step + 2 and time.monotonic() < end:
                time.sleep(0.005)
            came = handed_out() >= agent.step + 2
        updates.append((agent.step, began, came))
        assert batch["reward"].shape[0] == agent.batch_size
        agent._step += 1
        return {}

    monkeypatch.setattr(Agent, "train", train)
    learner = make_learner(ros, tmp_path, spec_file, depth, max_updates=6)
    ros.spin_until(learner.finished.done, 180, "six updates")
    assert learner.finished.result() is True and [u[0] for u in updates] == list(range(6))
    if depth:
        assert all(came for _, _, came in updates), \
            f"an update ended before the next one's batch was sampled: {updates}"
        assert all(began <= step + 1 + depth for step, began, _ in updates), \
            f"more than {depth} main batches sampled ahead: {updates}"
    else:  # sampled between updates: exactly one main batch per update so far, none ahead
        assert [began for _, began, _ in updates] == [step + 1 for step in range(6)], updates
    # each update's batches: a main one carrying 2 demo sequences of 8, and a positive one
    assert learner.counters["demo_sequences"] == 6 * 2
    stats = replay.service.stats()
    assert stats["expert_samples"] >= 6 and stats["positive_samples"] >= 6
    learner.stop()
    assert_ended_cleanly(learner)


@pytest.mark.parametrize("how", ["stop", "shutdown"])
@pytest.mark.parametrize("depth", [0, 2])
def test_a_stop_with_a_sample_request_in_flight_ends_cleanly(ros_mt, tmp_path, demos, spec_file,
                                                             monkeypatch, depth, how):
    """The replay server holds the first main sample request (a slow server, or one waiting
    for inserts under its ratio); the learner is stopped (destroy_node, a SIGTERM) or its
    context shut down (Ctrl-C) meanwhile. It must not wait for the answer."""
    ros = ros_mt
    replay = make_replay(ros, tmp_path, demos, spec_file)
    held, release, returned = threading.Event(), threading.Event(), threading.Event()
    sample = replay.service.sample

    def held_sample(table, *args):
        if table == "main" and not held.is_set():
            held.set()
            release.wait(120.0)
            returned.set()
        return sample(table, *args)

    monkeypatch.setattr(replay.service, "sample", held_sample)
    learner = make_learner(ros, tmp_path, spec_file, depth)
    try:
        ros.spin_until(held.is_set, 180, "the learner's first main sample request")
        assert learner.agent.step == 0
        if how == "stop":
            learner.stop()
        else:
            rclpy.shutdown(context=ros.context)  # what the SIGINT handler does
            learner._thread.join(timeout=60)
        assert_ended_cleanly(learner)
        assert learner.agent.step == 0
    finally:
        release.set()
        if held.is_set():  # the server's worker answers before the harness destroys its node
            returned.wait(10.0)
            time.sleep(0.5)
