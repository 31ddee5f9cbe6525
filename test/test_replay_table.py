"""Replay tables and the sequence sampler: FIFO eviction of whole episodes, pinned episodes,
uniform starts, padding of short episodes, and gathering across the ring's wrap."""

import numpy as np
import pytest

from myoe_agent.core.data.labels import label_episode
from myoe_agent.core.replay.columns import RingColumns, row_bytes
from myoe_agent.core.replay.sampler import choose_starts, sample_sequences
from myoe_agent.core.replay.server import replay_layout
from myoe_agent.core.replay.table import Table
from myoe_lab.bench_replay import bench_spec, synthetic_episode

SPEC = bench_spec(state_dim=3, action_dim=2, cameras=1, size=4)
LAYOUT = replay_layout(SPEC)


def episode(steps, marker, expert=False, seed=0):
    rng = np.random.default_rng(seed)
    ep = synthetic_episode(SPEC, steps, rng, marker=marker)
    ep["state"][:, 1] = np.arange(steps)  # row index, to check order after gathering
    return label_episode(ep, expert)


def test_fifo_eviction_of_whole_episodes():
    table = Table("main", LAYOUT, capacity=25)
    assert table.add(0, episode(10, 0)) == []
    assert table.add(1, episode(10, 1)) == []
    assert table.add(2, episode(10, 2)) == [0]  # 30 > 25: the oldest leaves
    assert table.keys() == [1, 2] and table.num_steps == 20
    assert table.add(3, episode(20, 3)) == [1, 2]
    assert table.keys() == [3] and table.num_steps == 20
    np.testing.assert_array_equal(table.episode(3)["state"][:, 0], 3)
    np.testing.assert_array_equal(table.episode(3)["state"][:, 1], np.arange(20))


def test_pinned_episodes_are_never_evicted_and_not_counted_against_capacity():
    table = Table("positive", LAYOUT, capacity=12)
    table.add(-1, episode(8, 9, expert=True), pinned=True)
    for key in range(5):
        table.add(key, episode(6, key))
    assert table.keys() == [-1, 3, 4] and table.num_pinned == 1
    assert table.num_steps == 8 + 12
    np.testing.assert_array_equal(table.episode(-1)["state"][:, 0], 9)


def test_refuses_what_cannot_fit():
    table = Table("main", LAYOUT, capacity=5)
    with pytest.raises(ValueError, match="exceeds the capacity"):
        table.add(0, episode(6, 0))
    table.add(0, episode(5, 0))
    with pytest.raises(ValueError, match="already holds"):
        table.add(0, episode(5, 0))
    with pytest.raises(ValueError, match="lacks columns"):
        table.add(1, {"reward": np.zeros(2, np.float32)})


def test_ring_wraps_and_gathers_across_the_end():
    ring = RingColumns({"reward": ((), np.float32)}, capacity=7)
    ring.write({"reward": np.arange(5, dtype=np.float32)})
    ring.free(5)
    start = ring.write({"reward": np.arange(10, 15, dtype=np.float32)})
    assert start == 5 and ring.head == 3
    np.testing.assert_array_equal(ring.take("reward", start + np.arange(5)), np.arange(10, 15))


def test_sequences_come_out_in_order_across_the_wrap():
    table = Table("main", LAYOUT, capacity=30)
    for key in range(5):  # 12-row episodes in a 30-row ring: later ones wrap
        table.add(key, episode(12, key, seed=key))
    batch = sample_sequences(table, 64, 8, np.random.default_rng(0))
    state = batch.columns["state"]
    assert state.shape == (64, 8, 3)
    np.testing.assert_array_equal(state[:, :, 0], batch.keys[:, None] * np.ones((1, 8)))
    np.testing.assert_array_equal(state[:, :, 1], batch.offsets[:, None] + np.arange(8))
    assert batch.columns["valid"].all()
    for i in range(4):
        source = table.episode(int(batch.keys[i]))
        rows = slice(batch.offsets[i], batch.offsets[i] + 8)
        np.testing.assert_array_equal(batch.columns["image/cam0"][i], source["image/cam0"][rows])


def test_every_column_and_label_is_in_the_batch():
    table = Table("main", LAYOUT, capacity=100)
    table.add(0, episode(20, 0))
    batch = sample_sequences(table, 3, 5, np.random.default_rng(0)).columns
    assert set(batch) == set(LAYOUT) | {"valid"}
    for key, (shape, dtype) in LAYOUT.items():
        assert batch[key].shape == (3, 5) + shape and batch[key].dtype == dtype
    assert batch["valid"].dtype == bool


def test_short_episodes_are_padded_and_masked():
    table = Table("main", LAYOUT, capacity=100)
    table.add(0, episode(3, 7))
    batch = sample_sequences(table, 2, 5, np.random.default_rng(0))
    np.testing.assert_array_equal(batch.columns["valid"], [[1, 1, 1, 0, 0]] * 2)
    np.testing.assert_array_equal(batch.columns["state"][:, :3, 0], 7)
    assert not batch.columns["state"][:, 3:].any() and not batch.columns["rho"][:, 3:].any()
    assert not batch.columns["is_first"][:, 3:].any() and batch.offsets.tolist() == [0, 0]


def test_mixed_pinned_and_ring_batch():
    table = Table("positive", LAYOUT, capacity=50)
    table.add(-1, episode(10, 100, expert=True), pinned=True)
    table.add(0, episode(10, 5))
    batch = sample_sequences(table, 200, 4, np.random.default_rng(1))
    keys = batch.keys
    assert set(keys.tolist()) == {-1, 0}
    np.testing.assert_array_equal(batch.columns["state"][:, 0, 0], np.where(keys < 0, 100, 5))
    np.testing.assert_array_equal(batch.columns["is_expert"][:, 0], keys < 0)


def test_starts_are_uniform_over_valid_positions():
    lengths = np.array([10, 4, 2])  # T=4: 7 starts, 1 start, 1 (padded) start
    episode_index, offset = choose_starts(lengths, 4, 90_000, np.random.default_rng(0))
    counts = np.bincount(episode_index, minlength=3) / 90_000
    np.testing.assert_allclose(counts, [7 / 9, 1 / 9, 1 / 9], atol=0.01)
    first = offset[episode_index == 0]
    assert first.min() == 0 and first.max() == 6
    np.testing.assert_allclose(np.bincount(first) / len(first), 1 / 7, atol=0.01)
    assert (offset[episode_index > 0] == 0).all()


def test_sampling_an_empty_table_or_bad_sizes_is_an_error():
    table = Table("main", LAYOUT, capacity=10)
    with pytest.raises(ValueError, match="empty"):
        sample_sequences(table, 1, 1, np.random.default_rng(0))
    table.add(0, episode(3, 0))
    with pytest.raises(ValueError, match="positive"):
        sample_sequences(table, 0, 4, np.random.default_rng(0))


def test_row_bytes():
    # state 3 + action 2 + reward + rho float32 = 7 * 4; image 4*4*3; 6 bool flags
    assert row_bytes(LAYOUT) == 7 * 4 + 48 + 6
