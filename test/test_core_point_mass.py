"""The point mass test environment and its scripted expert."""

import numpy as np
import pytest

from myoe_agent.core.data.episode import validate
from myoe_agent.core.loops.local_runner import expert_episode
from myoe_sim_bridge.envs.point_mass import PointMassEnv, PointMassExpert


def test_expert_solves_every_goal_and_episodes_match_the_format():
    env = PointMassEnv(seed=3)
    expert = PointMassExpert()
    goals = set()
    for i in range(10):
        episode = expert_episode(env, expert, seed=i).columns
        validate(episode, env.spec)
        assert episode["success"].any() and episode["success"][-1]
        assert len(episode["reward"]) == 51
        goals.add(tuple(np.round(episode["goal"][0], 3)))
    assert len(goals) == 10  # a new goal every episode


class RandomActions:
    """An 'expert' that acts uniformly at random."""

    def __init__(self, seed: int) -> None:
        self.rng = np.random.default_rng(seed)

    def reset(self, env) -> None:
        pass

    def act(self, obs) -> np.ndarray:
        return self.rng.uniform(-1, 1, 2)


def test_random_actions_rarely_succeed():
    env = PointMassEnv(seed=0)
    actions = RandomActions(0)  # one stream over the 40 episodes
    wins = [expert_episode(env, actions).end.success for _ in range(40)]
    assert np.mean(wins) < 0.4


def test_protocol_errors_and_options():
    env = PointMassEnv(seed=0, max_episode_steps=3, terminate_on_success=True)
    obs = env.reset()
    assert obs["is_first"] and obs["reward"] == 0.0 and obs["state"].dtype == np.float32
    with pytest.raises(ValueError, match="2 finite"):
        env.step(np.array([np.nan, 0.0]))
    for _ in range(3):
        obs = env.step(np.zeros(2))
    assert obs["is_last"] and not obs["is_terminal"]
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(2))
    with pytest.raises(ValueError, match="camera"):
        PointMassEnv(cameras=("side",))
    with pytest.raises(ValueError, match="task"):
        PointMassEnv(task="push")


def test_camera_shows_goal_and_point():
    env = PointMassEnv(cameras=("top",), use_state=False)
    assert env.spec.state_dim == 0 and env.spec.camera_names == ("top",)
    obs = env.reset(seed=1)
    image = obs["images"]["top"]
    assert image.shape == (64, 64, 3) and image.dtype == np.uint8
    assert (image[..., 1] == 200).any() and (image[..., 0] == 230).any()
    expert = PointMassExpert()
    expert.reset(env)
    assert expert.act(obs).shape == (2,)


def test_same_seed_same_episode():
    a = expert_episode(PointMassEnv(), PointMassExpert(), 7).columns
    b = expert_episode(PointMassEnv(), PointMassExpert(), 7).columns
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
