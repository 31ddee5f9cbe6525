"""Episodes in this process (core/loops/local_runner.py) are the graph actor's: the ActorLoop's
eval schedule, its drawn actions kept while the env steps with them clipped, whole episodes handed
to the sink (train ones; eval ones only when stored), the first reset seeded; a scripted expert
keeps what the robot received; N envs in lockstep go through the same loop's batch path."""

from __future__ import annotations

import numpy as np
import pytest

from myoe_agent.core.data.episode import validate
from myoe_agent.core.loops.actor_loop import ActorSettings
from myoe_agent.core.loops.local_runner import BatchRunner, LocalRunner, expert_episode
from myoe_sim_bridge.env_batch import EnvBatch
from myoe_sim_bridge.envs.point_mass import PointMassEnv, PointMassExpert

STEPS = 12


class WideActing:
    """Draws an action outside the bounds every step (the clip must reach the env only), and
    records each call's mode."""

    config_hash = "wide"

    def __init__(self) -> None:
        self.modes: list = []

    def initial_state(self, batch: int) -> dict:
        return {}

    def act_drawn(self, batch, state, mode):
        n = len(batch["is_first"])
        self.modes.append(mode)
        drawn = np.full((n, 2), 3.0, np.float32)
        return np.clip(drawn, -1.0, 1.0), drawn, {}


class RecordingEnv(PointMassEnv):
    """The point mass, recording the actions it is stepped with and the reset seeds."""

    def __init__(self, **kwargs) -> None:
        super().__init__(max_episode_steps=STEPS, **kwargs)
        self.stepped: list[np.ndarray] = []
        self.seeds: list[int | None] = []

    def reset(self, seed=None):
        self.seeds.append(seed)
        return super().reset(seed)

    def step(self, action):
        self.stepped.append(np.asarray(action))
        return super().step(action)


def test_episodes_follow_the_actors_schedule_and_keep_the_drawn_actions():
    env, acting, sent = RecordingEnv(), WideActing(), []
    runner = LocalRunner(env, acting, ActorSettings(eval_interval=2, eval_episodes=1,
                                                    wait_for_weights=False),
                         seed=5, on_chunk=sent.append)
    ends = [runner.episode().end for _ in range(6)]
    assert [e.mode for e in ends] == ["train", "train", "eval"] * 2
    assert [e.episode_id for e in ends] == list(range(6))
    assert [e.length for e in ends] == [STEPS] * 6
    assert ends[-1].train_episodes == 4 and ends[-1].eval_episodes == 2
    assert ends[-1].env_steps == 6 * STEPS
    assert env.seeds == [5] + [None] * 5  # the first reset seeded, then the env's stream
    assert [c.episode_id for c in sent] == [0, 1, 3, 4]  # train episodes only, whole
    assert all(c.final and c.index == 0 for c in sent)
    for chunk in sent:
        validate(chunk.columns, env.spec)
        assert (chunk.columns["action"][:-1] == 3.0).all()  # as drawn
    assert (np.abs(np.stack(env.stepped)) <= 1.0).all()  # the env got them clipped
    assert acting.modes[:STEPS] == ["train"] * STEPS


def test_a_mode_outside_the_schedule_and_stored_eval_episodes():
    sent = []
    runner = LocalRunner(RecordingEnv(), WideActing(),
                         ActorSettings(store_eval_episodes=True, wait_for_weights=False),
                         on_chunk=sent.append)
    finished = runner.episode(mode="eval")
    assert finished.end.mode == "eval" and [c.mode for c in sent] == ["eval"]
    assert runner.next_mode == "train" and runner.episode().end.mode == "train"
    assert len(finished.columns["reward"]) == STEPS + 1


def test_an_expert_episode_keeps_what_the_robot_received_and_repeats_with_its_seed():
    a = expert_episode(PointMassEnv(), PointMassExpert(), 7)
    b = expert_episode(PointMassEnv(), PointMassExpert(), 7)
    for key in a.columns:
        np.testing.assert_array_equal(a.columns[key], b.columns[key])
    spec = PointMassEnv().spec
    actions = a.columns["action"][:-1]
    np.testing.assert_array_equal(actions, np.stack([spec.clip_action(x) for x in actions]))
    assert a.end.success


@pytest.mark.parametrize("num_envs", [1, 3])
def test_a_batch_of_envs_runs_through_the_same_loop(num_envs):
    envs = EnvBatch([PointMassEnv(seed=i, max_episode_steps=STEPS) for i in range(num_envs)])
    sent = []
    runner = BatchRunner(envs, WideActing(), seed=0, on_chunk=sent.append)
    done = runner.run(3 * STEPS * num_envs)
    assert done >= 3 * STEPS * num_envs
    assert len(runner.ended) >= 2 * num_envs and {e.length for e in runner.ended} == {STEPS}
    assert len({e.episode_id for e in runner.ended}) == len(runner.ended)
    assert len(sent) == len(runner.ended)  # each ended train episode, whole
    for chunk in sent:
        validate(chunk.columns, envs.spec)


class SteerActing:
    """A deterministic policy, row by row (so a batch of rows acts as each row alone would),
    recording how many rows each forward pass had and in which modes."""

    config_hash = "steer"

    def __init__(self) -> None:
        self.calls: list[tuple[int, tuple]] = []

    def initial_state(self, batch: int) -> dict:
        return {}

    def act_drawn(self, batch, state, mode):
        self.calls.append((len(batch["is_first"]), tuple(np.atleast_1d(mode))))
        action = np.clip(-0.5 * batch["state"][:, :2], -1.0, 1.0).astype(np.float32)
        return action, action, {}


@pytest.mark.parametrize("eval_envs", [3, 2])
def test_an_eval_round_runs_as_one_batch_and_counts_as_the_schedules(eval_envs):
    """The round owed after a train episode, played on envs of its own: one forward pass per
    step for the whole round (or per group, with fewer envs than episodes), the same episodes
    as one env at a time on the same seeds, and counted by the runner's loop."""
    from myoe_agent.core.loops.eval_round import EvalRound

    acting = SteerActing()
    runner = LocalRunner(RecordingEnv(), acting, ActorSettings(
        eval_interval=1, eval_episodes=3, wait_for_weights=False), seed=1)
    assert runner.episode().end.mode == "train" and runner.next_mode == "eval"
    acting.calls.clear()
    seeds = [100, 101, 102]
    evals = [RecordingEnv(seed=s) for s in seeds[:eval_envs]]
    done = EvalRound(runner, evals).run()
    assert runner.next_mode == "train", "the round is over in the runner's schedule"
    assert [f.end.mode for f in done] == ["eval"] * 3
    assert [f.end.episode_id for f in done] == [1, 2, 3]
    assert [f.end.eval_episodes for f in done] == [1, 2, 3]
    assert [f.end.train_episodes for f in done] == [1, 1, 1]
    assert runner.actor.counts["eval_episodes"] == 3
    assert done[-1].end.env_steps == STEPS * 4, "one train episode and three eval ones"
    rows = [n for n, _ in acting.calls]
    assert rows == [eval_envs] * STEPS + [3 - eval_envs] * (STEPS if eval_envs < 3 else 0)
    assert all(set(modes) == {"eval"} for _, modes in acting.calls)
    # the same episodes as each alone on an env of that seed (with 2 envs, the third episode
    # is env 0's second: that env's stream after its first)
    alone = [RecordingEnv(seed=s) for s in seeds[:eval_envs]]
    solo = LocalRunner(alone[0], SteerActing(), ActorSettings(mode="eval",
                                                               wait_for_weights=False))
    for i, finished in enumerate(done):
        solo.env = alone[i % eval_envs]
        one = solo.episode()
        np.testing.assert_allclose(finished.columns["state"], one.columns["state"], atol=1e-6)
        assert finished.end.success == one.end.success
    runner.episode()
    assert runner.next_mode == "eval", "the schedule goes on: the next round after a train one"
