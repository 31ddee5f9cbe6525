"""The learner's training without ROS (core.loops.learner_loop) over a ReplayService in this
process: the in-process cadence against the train ratio, pretraining before the first weights,
weights every N updates, checkpoints and a resume that keeps the update count, metric rows, the
stop.

Agent.train and Agent.pretrain are replaced by stand-ins that count (the batches they get are
checked), so what is under test is the loop, not learning; a fake clock ticks one second per
reading. No duration is asserted."""

from __future__ import annotations

import csv

import numpy as np
import pytest
from fake_log import Log

from myoe_agent.core.conf.config import load_config
from myoe_agent.core.data.episode import column_dtype, column_shapes
from myoe_agent.core.loops.learner_loop import (
    LearnerLoop,
    LearnerSettings,
    ResumeError,
    open_agent,
)
from myoe_agent.core.replay.chunks import Chunk
from myoe_agent.core.replay.server import ReplayConfig, ReplayService
from myoe_agent.core.runtime.agent import Agent
from myoe_agent.core.runtime.update_batches import service_sample
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec("fake", "reach", state_dim=3, action_dim=2, action_low=(-1.0, -1.0),
                 action_high=(1.0, 1.0))
ROWS = 41  # per episode


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def episode(seed: int, success: bool = True) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    columns = {}
    for key, shape in column_shapes(SPEC).items():
        columns[key] = np.zeros((ROWS, *shape), column_dtype(key))
    columns["state"][:] = rng.normal(size=(ROWS, 3))
    columns["action"][:-1] = rng.uniform(-1, 1, size=(ROWS - 1, 2))
    columns["is_first"][0] = columns["is_last"][-1] = True
    columns["success"][-5:] = success
    columns["reward"][1:] = columns["success"][1:] - 1.0
    return columns


def replay(tmp_path, demos: int = 3, episodes: int = 1) -> ReplayService:
    service = ReplayService(SPEC, str(tmp_path / "replay"),
                            ReplayConfig(samples_per_insert=0.0, min_size_to_sample=1,
                                         max_sample_wait_s=0.0))
    for i in range(demos):
        assert service.insert(Chunk(episode(i), "demos", i, 0, True, is_expert=True)).accepted
    for i in range(episodes):
        assert service.insert(Chunk(episode(100 + i, False), "actor", i, 0, True)).accepted
    return service


@pytest.fixture
def counted(monkeypatch):
    """Agent.train / Agent.pretrain as stand-ins that count; what they were given."""
    seen = {"train": [], "pretrain": []}

    def train(agent, batch, positive=None):
        seen["train"].append((agent.step, batch, positive))
        agent._step += 1
        return {"loss/model": 1.0}

    def pretrain(agent, demos):
        seen["pretrain"].append((agent.step, demos))
        agent._step += 1
        return {"loss/expert": 0.5}

    monkeypatch.setattr(Agent, "train", train)
    monkeypatch.setattr(Agent, "pretrain", pretrain)
    return seen


def make_agent(**overrides) -> Agent:
    config = {"runtime.pretrain_updates": 0, "runtime.demo_fraction": 0.25, **overrides}
    return Agent(load_config("tiny", "myoe", config), SPEC, seed=0)


def make_loop(agent, service, run_dir="", **settings):
    published, log = [], Log()
    loop = LearnerLoop(agent, LearnerSettings(run_dir=str(run_dir), **settings),
                       service_sample(service, agent.sequence_length), published.append, log,
                       replay_stats=service.stats, clock=Clock())
    return loop, published, log


def test_the_in_process_cadence_follows_the_train_ratio(tmp_path, counted):
    agent = make_agent(**{"runtime.train_ratio": 64.0})  # 8 x 16 rows: 2 env steps an update
    loop, published, _ = make_loop(agent, replay(tmp_path), prefetch_depth=0, publish_every=10)
    loop.owe(51)
    assert loop.train_owed() == 25 and agent.step == 25  # 25.5 owed: the half waits
    loop.owe(51)
    assert loop.train_owed() == 26 and agent.step == 51 == 102 // 2
    assert loop.train_owed() == 0
    assert [w.learner_step for w in published] == [10, 20, 30, 40, 50]
    for _, batch, positive in counted["train"]:
        assert batch["reward"].shape == (8, 16) and positive["reward"].shape == (8, 16)
        assert batch["is_expert"][:2].all(), "the first 2 of 8 sequences are demos"
    assert loop.counters["demo_sequences"] == 51 * 2 and loop.counters["updates"] == 51


def test_pretraining_comes_before_the_first_weights(tmp_path, counted):
    agent = make_agent(**{"runtime.pretrain_updates": 3})
    loop, published, log = make_loop(agent, replay(tmp_path), tmp_path / "run",
                                     max_updates=5, publish_every=100, log_every_s=0.0)
    loop.start()
    assert not published, "the first weights come after pretraining"
    loop.run()
    assert [step for step, _ in counted["pretrain"]] == [0, 1, 2]
    assert all(demos["is_expert"].all() for _, demos in counted["pretrain"])
    assert [step for step, _, _ in counted["train"]] == [3, 4]
    assert [(w.version, w.learner_step) for w in published] == [(1, 3), (2, 5)]  # and the last
    assert log.said("info", "pretraining done at update 3; publishing the first weights")
    rows = list(csv.DictReader(open(tmp_path / "run" / "pretrain.csv")))
    assert [r["step"] for r in rows] == ["1", "2", "3"] and rows[0]["loss/expert"] == "0.5"
    assert loop.counters["pretrain_updates"] == 3


def test_without_demos_pretraining_is_skipped_and_the_weights_come(tmp_path, counted):
    agent = make_agent(**{"runtime.pretrain_updates": 3})
    loop, published, log = make_loop(agent, replay(tmp_path, demos=0), max_updates=2,
                                     publish_every=100)
    loop.run()
    assert not counted["pretrain"] and len(counted["train"]) == 2
    assert log.said("warning", "pretraining skipped: no expert demonstrations")
    assert log.said("warning", "no demo sequences in main batches")
    assert [w.learner_step for w in published] == [0, 2]
    assert loop.counters["demo_sequences"] == 0


@pytest.mark.parametrize("depth", [0, 2])
def test_weights_checkpoints_and_metric_rows_on_their_cadence(tmp_path, counted, depth):
    service = replay(tmp_path)
    agent = make_agent()
    loop, published, log = make_loop(agent, service, tmp_path / "run", max_updates=6,
                                     publish_every=2, log_every_s=0.0, checkpoint_every_s=7.0,
                                     prefetch_depth=depth, tensorboard=False)
    loop.start()
    loop.run()
    loop.close()
    # the initial weights, every 2 updates, and the last ones
    assert [w.learner_step for w in published] == [0, 2, 4, 6, 6]
    assert [w.version for w in published] == [1, 2, 3, 4, 5] and loop.version == 5
    assert all(w.config_hash == agent.config_hash for w in published)
    # a checkpoint once 7 clock seconds passed (3 readings an update, from 1 at the start:
    # after update 3 at 10 and update 6 at 19), and the last one
    assert [text.split()[1] for lv, text in log.lines if text.startswith("checkpoint")] == [
        "ckpt-000000003", "ckpt-000000006", "ckpt-000000006"]
    assert loop.checkpoints.latest().name == "ckpt-000000006"
    rows = list(csv.DictReader(open(tmp_path / "run" / "metrics.csv")))
    assert [r["step"] for r in rows] == ["1", "2", "3", "4", "5", "6"]
    assert {"loss/model", "updates_per_s", "batch_wait_fraction", "replay_steps"} <= set(rows[0])
    assert float(rows[-1]["replay_steps"]) == service.stats()["steps"] == 4 * ROWS
    assert log.said("info", "update 6 | ") == 1
    assert loop.stats()["updates"] == 6 and loop.stats()["weights_version"] == 5


def test_a_resumed_learner_keeps_its_update_count(tmp_path, counted):
    service, run_dir = replay(tmp_path), tmp_path / "run"
    log = Log()
    first = open_agent(make_agent(), run_dir, 2, SPEC, "cpu", log)
    assert log.said("info", f"new run in {run_dir}")
    loop, before, _ = make_loop(first, service, run_dir, max_updates=4, publish_every=2)
    loop.start()
    loop.run()
    assert [w.version for w in before] == [1, 2, 3, 4]  # at start, 2, 4 and the last
    resumed = open_agent(make_agent(), run_dir, 2, SPEC, "cpu", log)
    assert resumed is not first and resumed.step == 4
    assert log.said("info", "at update 4")
    loop, published, _ = make_loop(resumed, service, run_dir, max_updates=7, publish_every=100)
    loop.start()
    loop.run()
    assert resumed.step == 7 and [s for s, _, _ in counted["train"]] == list(range(7))
    assert published[-1].learner_step == 7 and loop.checkpoints.latest().name == "ckpt-000000007"
    # the weights versions go on from the first learner's (an actor never sees one go back)
    assert [w.version for w in published] == [5, 6] and loop.stats()["weights_version"] == 6
    with pytest.raises(ResumeError, match="made with another config"):
        open_agent(make_agent(**{"runtime.demo_fraction": 0.5}), run_dir, 2, SPEC, "cpu", log)


def test_a_stopped_loop_still_checkpoints_and_publishes(tmp_path, counted):
    loop, published, _ = make_loop(make_agent(), replay(tmp_path), tmp_path / "run")
    loop.stop_event.set()
    loop.run()
    assert not counted["train"] and loop.checkpoints.latest().name == "ckpt-000000000"
    assert [w.learner_step for w in published] == [0]


def test_an_error_fails_the_run_unless_the_shutdown_caused_it(tmp_path, counted):
    service = replay(tmp_path)
    down = {"now": False, "then": False}

    def sink(_):  # the first publication, after update 1, raises (during a shutdown, or not)
        down["now"] = down["then"]
        raise RuntimeError("publisher gone")

    for shut_down in (False, True):
        down["now"], down["then"] = False, shut_down
        agent = make_agent()
        loop = LearnerLoop(agent, LearnerSettings(run_dir=str(tmp_path / f"run{shut_down}"),
                                                  publish_every=1), service_sample(service, 16),
                           sink, Log(), shut_down=lambda: down["now"])
        if shut_down:
            loop.run()  # ends as a stop does: a checkpoint (no weights: the context is gone)
            assert loop.failed is None and loop.checkpoints.latest().name == "ckpt-000000001"
        else:
            with pytest.raises(RuntimeError, match="publisher gone"):
                loop.run()
            assert loop.failed == "training stopped: RuntimeError: publisher gone"
            assert loop.checkpoints.latest() is None


def test_the_learner_says_why_it_waits_and_when_updates_start(tmp_path, counted):
    """A replay too small to sample: the learner says so with the replay's counts, then, once
    episodes came, that the online updates start."""
    service = ReplayService(SPEC, str(tmp_path / "replay"), ReplayConfig(
        samples_per_insert=0.0, min_size_to_sample=2 * ROWS, max_sample_wait_s=0.0))

    class ArrivingLog(Log):
        """Two episodes come in as the learner says it waits for the third time."""

        def info(self, text):
            self.lines.append(("info", text))
            if self.said("info", "waiting for the replay") == 3:
                for i in range(2):
                    assert service.insert(Chunk(episode(200 + i), "actor", i, 0, True)).accepted

    agent, log = make_agent(), ArrivingLog()
    loop = LearnerLoop(agent, LearnerSettings(max_updates=2, log_every_s=0.0, prefetch_depth=0),
                       service_sample(service, agent.sequence_length), lambda w: None, log,
                       replay_stats=service.stats, clock=Clock())
    loop.run()
    assert log.said("info", "waiting for the replay before update 0: the replay holds 0 "
                    f"steps, sampling starts at {2 * ROWS}") == 3
    assert log.said("info", "online updates start at update 0") == 1
    assert agent.step == 2
