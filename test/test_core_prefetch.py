"""core.runtime.prefetch and core.runtime.update_batches without ROS: the next items are fetched
while the consumer holds one, never more than `depth` ahead; depth 0 fetches in the caller's
thread; a miss is asked again; close() cancels the fetch in flight and ends the thread; a fetch's
error reaches the consumer; with the replay's rate limiter underneath, prefetched main batches
count as sampled when handed out and the limiter still holds. Nothing here asserts a duration: the
waits are conditions, with a deadline only to fail instead of hanging."""

import threading
import time

import numpy as np
import pytest

from myoe_agent.core.replay import ReplayConfig, ReplayService
from myoe_agent.core.replay.server import NO_DEMOS
from myoe_agent.core.runtime.prefetch import Prefetcher
from myoe_agent.core.runtime.update_batches import NoDemos, ReplayBatches
from myoe_lab.bench_replay import bench_spec, chunks_of, synthetic_episode


def wait_for(condition, what, timeout=30.0):
    end = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > end:
            pytest.fail(f"timed out waiting for {what}", pytrace=False)
        time.sleep(0.001)


def get_item(prefetch, timeout=30.0):
    """The next item that is not None (None only says: nothing yet)."""
    end = time.monotonic() + timeout
    while (item := prefetch.get()) is None:
        if time.monotonic() > end:
            pytest.fail("no item came", pytrace=False)
    return item


def prefetch_threads():
    return [t for t in threading.enumerate() if t.name.startswith("prefetch")]


class Counting:
    """A fetch of 0, 1, 2, ... that records, as each fetch begins, how many items are ahead of
    the consumer: those queued, and this one. It begins once `watch(prefetcher)` is called."""

    def __init__(self):
        self.begun = self.most_ahead = 0
        self.threads = set()
        self.prefetch, self.go = None, threading.Event()

    def watch(self, prefetch):
        self.prefetch = prefetch
        self.go.set()
        return prefetch

    def __call__(self, cancel):
        assert self.go.wait(30.0)
        self.threads.add(threading.get_ident())
        self.most_ahead = max(self.most_ahead, self.prefetch.queued + 1)
        self.begun += 1
        return self.begun - 1


def test_depth_zero_fetches_in_the_callers_thread_when_asked():
    fetch = Counting()
    with fetch.watch(Prefetcher(fetch, 0)) as prefetch:
        assert fetch.begun == 0 and not prefetch_threads()
        assert [prefetch.get() for _ in range(3)] == [0, 1, 2]
        assert fetch.threads == {threading.get_ident()}


@pytest.mark.parametrize("depth", [1, 2, 3])
def test_the_next_items_are_fetched_while_the_consumer_holds_one_and_never_more(depth):
    fetch = Counting()
    with fetch.watch(Prefetcher(fetch, depth)) as prefetch:
        taken = []
        for _ in range(6):
            # the consumer "trains" on its item until the thread has fetched all it may
            wait_for(lambda: prefetch.queued == depth, f"{depth} items fetched ahead")
            taken.append(get_item(prefetch))
        assert taken == list(range(6))
        assert fetch.threads.isdisjoint({threading.get_ident()})
    # fetched and not yet taken, the one in flight included: never past the depth
    assert fetch.most_ahead == depth
    assert not prefetch_threads()


def test_a_miss_is_asked_again_and_never_queued():
    answers = iter([None, None, "a", None, "b"])
    with Prefetcher(lambda cancel: next(answers, None), 2) as prefetch:
        assert [get_item(prefetch), get_item(prefetch)] == ["a", "b"]
        assert prefetch.fetched == 2


@pytest.mark.parametrize("depth", [0, 2])
def test_close_cancels_the_fetch_in_flight_and_ends_the_thread(depth):
    began, saw_cancel = threading.Event(), threading.Event()

    def fetch(cancel):
        began.set()
        if cancel.wait(60.0):
            saw_cancel.set()
        return None

    prefetch = Prefetcher(fetch, depth)
    if depth:
        wait_for(began.is_set, "the fetch to begin")
        prefetch.close()
    else:  # the fetch runs in the consumer's thread: another thread closes meanwhile
        closer = threading.Thread(target=lambda: (began.wait(30.0), prefetch.close()))
        closer.start()
        assert prefetch.get() is None
        closer.join(30.0)
    assert saw_cancel.is_set() and not prefetch_threads()
    assert prefetch.get() is None, "a closed prefetcher fetches nothing"


def test_a_fetch_error_is_raised_by_get_in_the_consumers_thread():
    def fetch(cancel):
        raise RuntimeError("the replay is gone")

    with Prefetcher(fetch, 2) as prefetch:
        for _ in range(2):  # and again: the thread is over
            with pytest.raises(RuntimeError, match="the replay is gone"):
                get_item(prefetch)
    assert not prefetch_threads()


def test_the_depth_is_an_integer_of_at_least_zero():
    for bad in (-1, 1.5):
        with pytest.raises(ValueError, match="prefetch depth"):
            Prefetcher(lambda cancel: None, bad)


SPEC = bench_spec(state_dim=3, action_dim=2, cameras=0)
B, T = 2, 4


def insert(service, steps, episode_id):
    episode = synthetic_episode(SPEC, steps, np.random.default_rng(episode_id))
    for chunk in chunks_of(episode, "actor", episode_id):
        assert service.insert(chunk).accepted


def test_prefetched_main_batches_count_as_sampled_and_the_rate_limiter_still_holds(tmp_path):
    """samples_per_insert 1 with no error buffer: 40 inserted steps allow 5 batches of 2 x 4.
    The prefetcher (depth 2) gets those 5 and no more; the server counted each as it handed it
    out, taken or still queued; another insert lets the next ones through."""
    service = ReplayService(SPEC, str(tmp_path / "replay"), ReplayConfig(
        samples_per_insert=1.0, min_size_to_sample=8, error_buffer=0.0))
    insert(service, 40, 1)

    def fetch(cancel):
        result = service.sample("main", B, T, timeout_s=0.0)
        if not result.ready:
            cancel.wait(0.001)
            return None
        return result.sequences

    with Prefetcher(fetch, 2) as prefetch:
        taken = [get_item(prefetch) for _ in range(3)]
        wait_for(lambda: prefetch.queued == 2, "the last two allowed batches prefetched")
        stats = service.stats()  # 3 taken and 2 queued: all 5 counted as sampled
        assert stats["samples"] == 5 and stats["sampled_steps"] == 5 * B * T == 40
        taken += [get_item(prefetch) for _ in range(2)]
        # with room in the queue the thread asks again, and the limiter refuses it
        refused = service.stats()["not_ready"]
        wait_for(lambda: service.stats()["not_ready"] >= refused + 3, "refused samples")
        assert service.stats()["sampled_steps"] == 40 and prefetch.queued == 0
        assert service.limiter.allowance() == 0
        insert(service, 16, 2)  # 16 more steps: 2 more batches
        taken += [get_item(prefetch) for _ in range(2)]
        assert service.stats()["sampled_steps"] == 56 == len(taken) * B * T
        assert all(s.columns["state"].shape == (B, T, 3) for s in taken)


class FakeReplay:
    """sample(table, n, wait, cancel) with canned answers per table, recording the calls."""

    def __init__(self, demos=True, positive=True):
        self.calls = []
        self.demos, self.positive = demos, positive

    def __call__(self, table, n, wait, cancel):
        self.calls.append((table, n, wait))
        if table == "expert" and not self.demos:
            return None, f"{NO_DEMOS}: none loaded"
        if table == "positive" and not self.positive:
            return None, "no positive episode yet"
        value = {"main": 0.0, "expert": 1.0, "positive": 2.0}[table]
        return {"state": np.full((n, T, 3), value, np.float32)}, ""


def test_one_updates_batches_main_with_demo_sequences_and_positive():
    replay = FakeReplay()
    batches = ReplayBatches(replay, batch_size=4, demo_rows=1, use_positive=True)
    update = batches.update(threading.Event())
    assert [c[0] for c in replay.calls] == ["main", "expert", "positive"]
    assert replay.calls[-1][2] == 0.0, "the positive batch never waits"
    np.testing.assert_array_equal(update.main["state"][:, 0, 0], [1, 0, 0, 0])
    assert update.positive["state"].shape == (4, T, 3) and update.demo_sequences == 1
    replay.positive = False
    assert batches.update(threading.Event()).positive is None


def test_a_replay_without_demos_ends_pretraining_and_the_mixing_once():
    warned = []
    batches = ReplayBatches(FakeReplay(demos=False), 4, 1, False, warned.append)
    with pytest.raises(NoDemos, match=NO_DEMOS):
        batches.demos(threading.Event())
    first = batches.update(threading.Event())
    second = batches.update(threading.Event())
    assert first.demo_sequences == second.demo_sequences == 0 and batches.demo_rows == 0
    assert len(warned) == 1 and first.positive is None
