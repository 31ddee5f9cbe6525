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
