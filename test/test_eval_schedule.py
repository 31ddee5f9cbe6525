"""The sparse-middle evaluation schedule (core/loops/eval_schedule.py, protocol eval_schedule
"ends"): the rounds the headline reads (the first and the last last_n evaluation episodes) come
at the same training episodes as with a round after every eval_interval, far fewer steps are
evaluated in all, the actor (graph or in-process: the same ActorLoop) follows it, and the
cell-time model counts what the runner does."""

from __future__ import annotations

import dataclasses

import pytest
from test_local_runner import RecordingEnv, WideActing

from myoe_agent.core.loops.actor_loop import ActorSettings
from myoe_agent.core.loops.eval_schedule import EvalSchedule
from myoe_agent.core.loops.local_runner import LocalRunner
from myoe_lab.cell_time import CellSize
from myoe_lab.evaluate import graph_config
from myoe_lab.protocol import Protocol


def rounds_at(schedule: EvalSchedule, episodes: int) -> list[int]:
    return [k for k in range(1, episodes + 1) if schedule.round_after(k)]


def test_a_100k_cell_keeps_its_headline_rounds_and_evaluates_less_than_half():
    every = Protocol(env_steps=100_000, runner="in_process")
    ends = dataclasses.replace(every, eval_schedule="ends")
    assert every.train_episodes == ends.train_episodes == 667
    dense, sparse = rounds_at(every.schedule(), 667), rounds_at(ends.schedule(), 667)
    assert len(dense) == 133 and len(sparse) == 58
    per_round = every.eval_episodes
    headline = every.last_n // per_round  # rounds holding the first / last 100 episodes
    assert sparse[:headline] == dense[:headline] == list(range(5, 101, 5))
    assert sparse[-headline:] == dense[-headline:] == list(range(570, 666, 5))
    middle = sparse[headline:-headline]
    assert middle == list(range(125, 551, 25))  # the learning curve in between
    assert len(sparse) * per_round * every.episode_steps == 43_500  # was 99,750 eval steps


def test_a_run_too_short_for_a_sparse_middle_evaluates_as_before():
    p = Protocol(env_steps=20_000, eval_schedule="ends")  # 134 episodes: dense ends overlap
    assert p.schedule() == EvalSchedule(5)
    assert rounds_at(p.schedule(), 134) == list(range(5, 131, 5))


def test_ends_needs_an_env_step_or_episode_budget_and_a_known_name():
    with pytest.raises(ValueError, match="env-step or episode budget"):
        Protocol(minutes=5, eval_schedule="ends")
    # an episode budget places the last rounds too: 400 episodes, the first and last 100
    # evaluation episodes (20 rounds of 5, a round every 5 training episodes) dense
    p = Protocol(episodes=400, eval_schedule="ends", eval_interval=5, eval_episodes=5)
    assert (p.schedule().dense_first, p.schedule().dense_from) == (100, 300)
    with pytest.raises(ValueError, match="eval_schedule must be one of"):
        Protocol(env_steps=1000, eval_schedule="sometimes")
    with pytest.raises(ValueError, match="must not be negative"):
        ActorSettings(eval_sparse_interval=-1)


def test_the_actor_follows_the_schedule_in_process_and_the_graph_gets_the_same():
    schedule = EvalSchedule(interval=2, sparse_interval=4, dense_first=2, dense_from=8)
    assert rounds_at(schedule, 10) == [2, 4, 8, 10]
    settings = ActorSettings(eval_interval=2, eval_episodes=1, eval_sparse_interval=4,
                             eval_dense_first=2, eval_dense_from=8, wait_for_weights=False)
    runner = LocalRunner(RecordingEnv(), WideActing(), settings, seed=0, on_chunk=lambda c: 0)
    modes = [runner.episode().end.mode for _ in range(14)]
    trained = [modes[:i + 1].count("train") for i, m in enumerate(modes) if m == "eval"]
    assert trained == [2, 4, 8, 10]  # a round after train episodes 2, 4, 8 and 10 only
    p = Protocol(env_steps=100_000, eval_schedule="ends")
    actor = graph_config(p, p.run_dir or ".", ".")["actor"]["parameters"]
    assert {k: actor[k] for k in p.actor_eval_settings()} == p.actor_eval_settings()
    assert (actor["eval_sparse_interval"], actor["eval_dense_first"],
            actor["eval_dense_from"]) == (25, 100, 565)


def test_the_cell_time_model_counts_the_rounds_the_runner_plays():
    every = Protocol(env_steps=100_000, runner="in_process")
    ends = dataclasses.replace(every, eval_schedule="ends")
    a = CellSize.of_protocol(every, 0.03125, 1200)
    b = CellSize.of_protocol(ends, 0.03125, 1200)
    assert a.eval_env_steps == 99_750 and b.eval_env_steps == 43_500
    assert a.train_env_steps == b.train_env_steps == 100_050
    assert a.online_updates == b.online_updates  # the last episode is followed by no round
