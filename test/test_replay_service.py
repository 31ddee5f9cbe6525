"""ReplayService without ROS: chunks in, labels, tables, bad input refused and counted, eval
episodes dropped, sampling with the rate limiter, and expert demonstrations."""

import threading
import time

import numpy as np
import pytest

from myoe_agent.core.data.episode_io import save_episode
from myoe_agent.core.data.labels import label_episode, preference_labels
from myoe_agent.core.replay import Chunk, ReplayConfig, ReplayError, ReplayService
from myoe_lab.bench_replay import bench_spec, chunks_of, synthetic_episode

SPEC = bench_spec(state_dim=3, action_dim=2, cameras=1, size=4)
OPEN = ReplayConfig(samples_per_insert=0, min_size_to_sample=1)


def make(tmp_path, config=OPEN, demos=()):
    return ReplayService(SPEC, str(tmp_path / "replay"), config, demo_paths=demos)


def episode(steps=10, success_at=None, marker=0.0, seed=0):
    return synthetic_episode(SPEC, steps, np.random.default_rng(seed), success_at, marker)


def insert(service, ep, episode_id=0, chunk_length=0, **kwargs):
    results = [service.insert(c) for c in chunks_of(ep, "actor", episode_id, chunk_length,
                                                     **kwargs)]
    assert all(r.accepted for r in results), [r.message for r in results]
    return results[-1]


def test_episodes_are_labelled_and_go_to_their_tables(tmp_path):
    service = make(tmp_path)
    insert(service, episode(10, success_at=6, marker=1), episode_id=1)
    result = insert(service, episode(8, marker=2), episode_id=2)
    assert result.stored_steps == 18 and "main" in result.message
    main, positive = service.tables["main"], service.tables["positive"]
    assert len(main) == 2 and len(positive) == 1
    stored = positive.episode(positive.keys()[0])
    np.testing.assert_array_equal(stored["state"][:, 0], 1)
    expected = preference_labels(np.arange(10) >= 6, is_expert=False)
    np.testing.assert_array_equal(stored["rho"], expected)
    np.testing.assert_array_equal(stored["has_succeeded"], np.arange(10) >= 6)
    failed = main.episode(main.keys()[1])
    assert (failed["rho"][1:] < 0).all() and not failed["is_expert"].any()
    stats = service.stats()
    assert (stats["episodes"], stats["steps"], stats["positive_episodes"]) == (2, 18, 1)
    assert stats["inserts"] == 2 and stats["inserted_steps"] == 18


def test_an_episode_in_chunks_equals_the_whole(tmp_path):
    service = make(tmp_path)
    ep = episode(11, success_at=3, marker=4)
    results = [service.insert(c) for c in chunks_of(ep, "actor", 5, chunk_length=4)]
    assert [r.accepted for r in results] == [True, True, True]
    assert service.stats()["pending_episodes"] == 0 and service.stats()["inserts"] == 3
    main = service.tables["main"]
    stored = main.episode(main.keys()[0])
    for key in ep:
        np.testing.assert_array_equal(stored[key], ep[key])


def _bad(mutate, **chunk_args):
    ep = episode(6)
    mutate(ep)
    base = dict(source="actor", episode_id=0, chunk_index=0, is_final=True)
    base.update(chunk_args)
    return Chunk(ep, **base)


BAD_CHUNKS = {
    "wrong state size": (lambda e: e.update(state=np.zeros((6, 4), np.float32)), "shape"),
    "wrong dtype": (lambda e: e.update(action=e["action"].astype(np.float64)), "dtype"),
    "NaN": (lambda e: e["reward"].__setitem__(2, np.nan), "NaN"),
    "missing column": (lambda e: e.pop("image/cam0"), "lacks"),
    "unknown column": (lambda e: e.update(extra=np.zeros(6, np.float32)), "unknown"),
    "label column": (lambda e: e.update(rho=np.zeros(6, np.float32)), "label"),
    "ragged lengths": (lambda e: e.update(reward=np.zeros(5, np.float32)), "shape"),
    "no is_first": (lambda e: e["is_first"].__setitem__(0, False), "is_first"),
    "no is_last": (lambda e: e["is_last"].__setitem__(-1, False), "is_last"),
    "terminal mid-episode": (lambda e: e["is_terminal"].__setitem__(2, True), "is_terminal"),
}


@pytest.mark.parametrize("name", BAD_CHUNKS)
def test_malformed_chunks_are_refused_and_counted(tmp_path, name, caplog):
    mutate, words = BAD_CHUNKS[name]
    service = make(tmp_path)
    result = service.insert(_bad(mutate))
    assert not result.accepted and words in result.message
    assert service.stats()["rejected_chunks"] == 1 and service.stats()["episodes"] == 0
    assert words in caplog.text  # logged as an error


def test_bad_mode_and_out_of_order_chunks_are_refused(tmp_path):
    service = make(tmp_path)
    assert "mode" in service.insert(_bad(lambda e: None, mode="test")).message
    chunks = chunks_of(episode(9), "actor", 3, chunk_length=3)
    assert service.insert(chunks[0]).accepted
    skipped = service.insert(chunks[2])
    assert not skipped.accepted and "out of order: expected chunk 1" in skipped.message
    assert not service.insert(chunks_of(episode(9), "other", 3, 3)[1]).accepted
    assert service.insert(chunks[1]).accepted and service.insert(chunks[2]).accepted
    assert service.stats()["rejected_chunks"] == 3 and service.stats()["episodes"] == 1


def test_a_new_chunk_zero_starts_an_open_episode_over(tmp_path):
    service = make(tmp_path)
    first = chunks_of(episode(9, marker=1), "actor", 3, chunk_length=3)
    assert service.insert(first[0]).accepted
    insert(service, episode(4, marker=2), episode_id=3)
    stats = service.stats()
    assert stats["abandoned_episodes"] == 1 and stats["pending_episodes"] == 0
    main = service.tables["main"]
    np.testing.assert_array_equal(main.episode(main.keys()[0])["state"][:, 0], 2)


def test_eval_episodes_are_counted_not_stored(tmp_path):
    service = make(tmp_path)
    insert(service, episode(9), episode_id=1, chunk_length=4, mode="eval")
    stats = service.stats()
    assert stats["eval_episodes_dropped"] == 1 and stats["eval_chunks_dropped"] == 3
    assert stats["episodes"] == 0 and stats["bytes_on_disk"] == 0


def test_sampling_waits_for_the_minimum_size_then_answers(tmp_path):
    service = make(tmp_path, ReplayConfig(samples_per_insert=0, min_size_to_sample=15))
    early = service.sample("main", 2, 4, timeout_s=0.0)
    assert not early.ready and "sampling starts at 15" in early.message
    insert(service, episode(10), 1)
    insert(service, episode(10), 2)
    batch = service.sample("main", 2, 4)
    assert batch.ready and batch.sequences.columns["state"].shape == (2, 4, 3)
    assert service.stats()["samples"] == 1 and service.stats()["not_ready"] == 1


def test_rate_limiter_holds_the_learner_and_an_insert_releases_a_waiting_sample(tmp_path):
    config = ReplayConfig(samples_per_insert=1, min_size_to_sample=1, error_buffer=0)
    service = make(tmp_path, config)
    insert(service, episode(10), 1)  # allowance: 10 steps
    assert service.sample("main", 2, 5).ready
    held = service.sample("main", 1, 5, timeout_s=0.05)
    assert not held.ready and "rate limited" in held.message
    results = []
    waiter = threading.Thread(target=lambda: results.append(
        service.sample("main", 2, 5, timeout_s=5.0)))
    started = time.monotonic()
    waiter.start()
    time.sleep(0.2)
    insert(service, episode(10), 2)  # an insert goes through while the sample waits
    waiter.join(5.0)
    assert results and results[0].ready and time.monotonic() - started < 4.0
    stats = service.stats()
    assert stats["sampled_steps"] == 20 and stats["inserted_steps"] == 20


def test_the_insert_side_holds_an_actor_while_the_learner_lags_and_a_sample_releases_it(
        tmp_path):
    config = ReplayConfig(samples_per_insert=2, min_size_to_sample=1, error_buffer=8)
    service = make(tmp_path, config)
    assert service.may_insert() == (True, "")  # nothing owed yet
    insert(service, episode(10), 1)  # the learner owes 2 x 10 rows, more than the buffer of 8
    allowed, why = service.may_insert(timeout_s=0.05)
    assert not allowed and "learner behind the train ratio" in why
    results = []
    waiter = threading.Thread(target=lambda: results.append(service.may_insert(timeout_s=5.0)))
    started = time.monotonic()
    waiter.start()
    time.sleep(0.2)
    assert service.sample("main", 2, 4).ready  # 8 rows: owes 14, still more than 8
    time.sleep(0.2)
    assert not results, "released before the learner caught up"
    assert service.sample("main", 2, 4).ready  # owes 6: the waiting actor goes on
    waiter.join(5.0)
    assert results == [(True, "")] and time.monotonic() - started < 4.0
    stats = service.stats()
    assert stats["insert_waits"] == 1 and stats["samples_per_insert"] == 2


def test_the_insert_side_never_holds_without_a_ratio_or_before_sampling_can_start(tmp_path):
    no_ratio = make(tmp_path / "a", ReplayConfig(samples_per_insert=0, min_size_to_sample=1))
    for i in range(3):
        insert(no_ratio, episode(10), i)
    assert no_ratio.may_insert() == (True, "")
    too_small = make(tmp_path / "b", ReplayConfig(samples_per_insert=32, min_size_to_sample=50,
                                                  error_buffer=0))
    insert(too_small, episode(10), 1)  # owes 352 rows, but the learner cannot sample yet
    assert too_small.may_insert() == (True, "")


def test_the_two_sides_of_the_ratio_never_wait_for_each_other(tmp_path):
    """With an error buffer smaller than a batch, an actor held at lag > buffer would leave a
    learner that waits for lag >= batch - buffer stuck too; the insert side holds only beyond
    the last batch's size."""
    config = ReplayConfig(samples_per_insert=1, min_size_to_sample=1, error_buffer=2)
    service = make(tmp_path, config)
    insert(service, episode(20), 1)
    for _ in range(2):
        assert service.sample("main", 2, 5).ready  # 10 rows each: owes 0
    insert(service, episode(5), 2)  # owes 5: more than the buffer, less than batch - buffer
    assert service.limiter.lag() == 5
    assert not service.sample("main", 2, 5, timeout_s=0.0).ready  # the learner waits...
    assert service.may_insert() == (True, "")  # ...so the actor must not


def test_sample_timeout_is_capped(tmp_path):
    service = make(tmp_path, ReplayConfig(min_size_to_sample=1000, max_sample_wait_s=0.1))
    started = time.monotonic()
    assert not service.sample("main", 1, 1, timeout_s=60.0).ready
    assert time.monotonic() - started < 1.0


def test_positive_table_needs_an_episode_and_rides_along(tmp_path):
    service = make(tmp_path, ReplayConfig(samples_per_insert=1, min_size_to_sample=1,
                                          error_buffer=0))
    insert(service, episode(6), 1)
    answer = service.sample("positive", 1, 3)
    assert not answer.ready and "positive table is empty" in answer.message
    insert(service, episode(6, success_at=2), 2)
    for _ in range(5):  # not limited by the ratio
        assert service.sample("positive", 4, 3).ready
    assert service.stats()["positive_samples"] == 5 and service.stats()["sampled_steps"] == 0


def test_bad_sample_requests_say_why(tmp_path):
    service = make(tmp_path)
    assert "unknown table" in service.sample("replay", 1, 1).message
    assert "positive" in service.sample("main", 0, 4).message
    assert "max_batch_steps" in service.sample("main", 1 << 12, 1 << 12).message


def _write_demos(folder, count, steps=5):
    folder.mkdir(parents=True)
    for i in range(count):
        ep = episode(steps, success_at=steps - 1, marker=100 + i, seed=i)
        save_episode(folder / f"demo-{i}.safetensors", label_episode(ep, True),
                     {"is_expert": True})


def test_demos_are_expert_pinned_in_both_tables_and_never_copied(tmp_path):
    _write_demos(tmp_path / "demos", 3)
    config = ReplayConfig(capacity=20, positive_capacity=20, samples_per_insert=0,
                          min_size_to_sample=1)
    service = make(tmp_path, config, demos=[str(tmp_path / "demos")])
    for i in range(6):  # fill both tables past capacity
        insert(service, episode(10, success_at=5, marker=i), i)
    for name in ("main", "positive"):
        table = service.tables[name]
        markers = [table.episode(k)["state"][0, 0] for k in table.keys()]
        assert markers[:3] == [100, 101, 102] and markers[3:] == [4, 5]
        assert table.episode(table.keys()[0])["is_expert"].all()
    stats = service.stats()
    assert stats["expert_episodes"] == 3 and stats["demo_episodes"] == 3
    stored = list((tmp_path / "replay" / "episodes").iterdir())
    assert len(stored) == 2  # the demos are not in the replay directory
    again = make(tmp_path, config, demos=[str(tmp_path / "demos")])
    assert again.tables["main"].keys() == service.tables["main"].keys()
    assert again.stats()["episodes"] == 5


def test_unusable_demos_stop_the_server_with_their_name(tmp_path):
    with pytest.raises(ReplayError, match=r"does not exist: record the demos first.*or start "
                       r"without demos \(demo_paths: \[\]"):
        make(tmp_path, demos=[str(tmp_path / "nowhere")])
    (tmp_path / "empty").mkdir()
    with pytest.raises(ReplayError, match="no \\*.safetensors"):
        make(tmp_path, demos=[str(tmp_path / "empty")])
    _write_demos(tmp_path / "demos", 1)
    path = tmp_path / "demos" / "demo-0.safetensors"
    path.write_bytes(path.read_bytes()[:-7])
    with pytest.raises(ReplayError, match="demo-0"):
        make(tmp_path, demos=[str(path)])
    other = bench_spec(state_dim=5, action_dim=2, cameras=1, size=4)
    wrong = synthetic_episode(other, 4, np.random.default_rng(0))
    save_episode(tmp_path / "wrong.safetensors", wrong)
    with pytest.raises(ReplayError, match="does not fit the robot"):
        make(tmp_path, demos=[str(tmp_path / "wrong.safetensors")])


def test_concurrent_inserts_and_samples_stay_consistent(tmp_path):
    config = ReplayConfig(capacity=200, samples_per_insert=4, min_size_to_sample=1,
                          error_buffer=16)
    service = make(tmp_path, config)
    errors, done = [], threading.Event()

    def actor(source):
        try:
            for i in range(15):
                for chunk in chunks_of(episode(9, success_at=4 if i % 3 else None, seed=i),
                                       source, i, chunk_length=4):
                    assert service.insert(chunk).accepted
        except Exception as err:  # noqa: BLE001 - reported by the test below
            errors.append(err)

    def learner():
        while not done.is_set():
            for table in ("main", "positive"):
                answer = service.sample(table, 2, 4, timeout_s=0.01)
                if answer.ready:
                    assert answer.sequences.columns["reward"].shape == (2, 4)

    actors = [threading.Thread(target=actor, args=(f"a{i}",)) for i in range(2)]
    learners = [threading.Thread(target=learner) for _ in range(2)]
    for thread in actors + learners:
        thread.start()
    for thread in actors:
        thread.join(30)
    done.set()
    for thread in learners:
        thread.join(30)
    assert not errors
    stats = service.stats()
    assert stats["inserted_episodes"] == 30 and stats["inserts"] == 90
    assert stats["steps"] == 198 and stats["sampled_steps"] <= 4 * 270 + 16
    assert stats["samples"] > 0 and stats["pending_episodes"] == 0


def test_the_expert_table_samples_only_the_demos_from_the_start_and_off_the_ratio(tmp_path):
    """The learner's demo bootstrap: "expert" sequences (pretraining before any episode, and
    demo sequences in every main batch) come from the pinned demos only, before the main
    table's minimum size is reached, and never count against the train ratio."""
    assert "no expert demonstrations" in make(tmp_path / "none").sample("expert", 1, 3).message
    _write_demos(tmp_path / "demos", 2)
    config = ReplayConfig(samples_per_insert=1, min_size_to_sample=1000, error_buffer=0)
    service = make(tmp_path, config, demos=[str(tmp_path / "demos")])
    assert not service.sample("main", 1, 3).ready  # below the minimum size
    for i in range(3):
        insert(service, episode(10, success_at=5, marker=i), i)  # positive, not expert
    for _ in range(20):
        answer = service.sample("expert", 4, 3)
        assert answer.ready, answer.message
        batch = answer.sequences.columns
        assert batch["is_expert"].all()
        assert set(np.unique(batch["state"][..., 0])) <= {100.0, 101.0}  # the demos' markers
    stats = service.stats()
    assert stats["expert_samples"] == 20 and stats["sampled_steps"] == 0
