"""EpisodeBuffer turns observation/action rows into core.data.episode columns and chunks."""

import numpy as np
import pytest

from myoe_agent.core.data import episode
from myoe_agent.core.loops.episode_buffer import EpisodeBuffer
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec(robot="t", task="t", state_dim=3, action_dim=2, action_low=(-1, -1),
                 action_high=(1, 1))


def row(t: int, last: bool = False, success: bool = False) -> dict:
    return {"state": np.full(3, t, np.float32), "reward": np.float32(t), "success": success,
            "is_first": t == 0, "is_last": last, "is_terminal": False}


def run_episode(buffer: EpisodeBuffer, steps: int) -> list:
    chunks = []
    for t in range(steps + 1):
        buffer.add_observation(row(t, last=t == steps, success=t == 2))
        if t < steps:
            buffer.add_action(np.array([t, -t], np.float32) / 10)
        while buffer.chunk_ready():
            chunks.append(buffer.take_chunk())
    return chunks


def test_whole_episode_is_one_valid_chunk():
    buffer = EpisodeBuffer(SPEC)
    chunks = run_episode(buffer, 4)
    assert len(chunks) == 1
    columns, index, final = chunks[0]
    assert index == 0 and final
    episode.validate(columns, SPEC)
    np.testing.assert_array_equal(columns["state"][:, 0], np.arange(5))
    np.testing.assert_allclose(columns["action"][:, 0], [0, .1, .2, .3, 0])  # zeros last row
    assert buffer.episode_return == 1 + 2 + 3 + 4 and buffer.succeeded and buffer.length == 5


def test_long_episode_comes_in_ordered_chunks_that_join_back():
    buffer = EpisodeBuffer(SPEC, chunk_length=2)
    chunks = run_episode(buffer, 6)
    assert [c[1] for c in chunks] == list(range(len(chunks)))
    assert [c[2] for c in chunks] == [False] * (len(chunks) - 1) + [True]
    joined = episode.concatenate([c[0] for c in chunks])
    episode.validate(joined, SPEC)
    np.testing.assert_array_equal(joined["state"][:, 0], np.arange(7))


def test_rows_out_of_order_are_refused():
    buffer = EpisodeBuffer(SPEC)
    with pytest.raises(episode.EpisodeError, match="without is_first"):
        buffer.add_observation(row(1))
    buffer.add_observation(row(0))
    with pytest.raises(episode.EpisodeError, match="without an action"):
        buffer.add_observation(row(1))
    bad = row(1)
    bad["state"] = np.zeros(4, np.float32)
    buffer.add_action(np.zeros(2))
    with pytest.raises(episode.EpisodeError, match="shape"):
        buffer.add_observation(bad)


def test_a_new_first_observation_restarts_the_episode():
    buffer = EpisodeBuffer(SPEC)
    buffer.add_observation(row(0))
    buffer.add_action(np.zeros(2))
    chunks = run_episode(buffer, 2)
    assert len(chunks) == 1 and len(chunks[0][0]["reward"]) == 3
