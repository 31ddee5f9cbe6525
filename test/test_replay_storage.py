"""Persistence of the replay: a restarted service serves the same contents (evictions and table
membership included), open episodes survive a restart, corrupt files are quarantined (or stop
the server), a full disk refuses the insert and keeps serving, another robot's directory is
refused."""

import errno
import io
import logging

import numpy as np
import pytest

from myoe_agent.core.data import episode_io
from myoe_agent.core.replay import CorruptFileError, DirectoryError, ReplayConfig, ReplayService
from myoe_lab.bench_replay import bench_spec, chunks_of, synthetic_episode

SPEC = bench_spec(state_dim=3, action_dim=2, cameras=1, size=4)
SMALL = ReplayConfig(capacity=100, positive_capacity=100, samples_per_insert=0,
                     min_size_to_sample=1)


def make(directory, config=SMALL, spec=SPEC):
    return ReplayService(spec, str(directory), config)


def episode(steps, success=False, marker=0.0):
    rng = np.random.default_rng(int(marker))
    return synthetic_episode(SPEC, steps, rng, steps // 2 if success else None, marker)


def insert(service, ep, episode_id, chunk_length=0):
    results = [service.insert(c) for c in chunks_of(ep, "actor", episode_id, chunk_length)]
    return results[-1]


def contents(service):
    """Each table's episodes, in order, as (marker, every column)."""
    out = {}
    for name, table in service.tables.items():
        out[name] = [table.episode(k) for k in table.keys()]
    return out


def assert_same_contents(a, b):
    ca, cb = contents(a), contents(b)
    for name in ca:
        assert [e["state"][0, 0] for e in ca[name]] == [e["state"][0, 0] for e in cb[name]]
        for ea, eb in zip(ca[name], cb[name]):
            for key in ea:
                np.testing.assert_array_equal(ea[key], eb[key])


def test_restart_serves_the_same_contents_after_evictions(tmp_path):
    service = make(tmp_path)
    # A (positive, 10), B (50), C (60): C evicts A and B from main, A stays positive-only.
    # Replaying the files without their table tags would wrongly keep A in main (10 + 60).
    insert(service, episode(10, success=True, marker=1), 1)
    insert(service, episode(50, marker=2), 2)
    insert(service, episode(60, marker=3), 3)
    for i in range(4, 9):
        insert(service, episode(30, success=i % 2 == 0, marker=i), i)
    restarted = make(tmp_path)
    assert_same_contents(service, restarted)
    assert restarted.stats()["restored_episodes"] == len(
        set(service.tables["main"].keys()) | set(service.tables["positive"].keys()))
    names = sorted(p.name for p in (tmp_path / "episodes").iterdir())
    assert names[0] == "ep-000000000000-positive.safetensors"
    assert insert(restarted, episode(5, marker=9), 9).accepted  # sequence numbers go on
    assert restarted.tables["main"].keys()[-1] == 8


def test_an_open_episode_continues_after_a_restart(tmp_path):
    ep = episode(12, success=True, marker=7)
    chunks = chunks_of(ep, "actor", 42, chunk_length=5)
    service = make(tmp_path)
    assert service.insert(chunks[0]).accepted and service.insert(chunks[1]).accepted
    assert len(list((tmp_path / "pending").rglob("chunk-*"))) == 2  # on disk before the ack
    restarted = make(tmp_path)
    assert restarted.stats()["pending_episodes"] == 1
    assert restarted.insert(chunks[2]).accepted
    main = restarted.tables["main"]
    stored = main.episode(main.keys()[0])
    for key in ep:
        np.testing.assert_array_equal(stored[key], ep[key])
    assert not list((tmp_path / "pending").iterdir())


def test_a_pending_copy_of_a_stored_episode_is_removed(tmp_path):
    """A crash between storing the whole episode and removing its chunks leaves both."""
    chunks = chunks_of(episode(8, marker=3), "actor", 1, chunk_length=4)
    service = make(tmp_path)
    service.insert(chunks[0])
    kept = {p: p.read_bytes() for p in (tmp_path / "pending").rglob("chunk-*")}
    service.insert(chunks[1])
    for path, data in kept.items():
        path.parent.mkdir(exist_ok=True)
        path.write_bytes(data)
    restarted = make(tmp_path)
    assert restarted.stats()["pending_episodes"] == 0 and restarted.stats()["episodes"] == 1
    assert not list((tmp_path / "pending").iterdir())


def test_a_corrupt_file_is_quarantined_with_an_error(tmp_path, caplog):
    service = make(tmp_path)
    for i in range(3):
        insert(service, episode(10, marker=i), i)
    victim = sorted((tmp_path / "episodes").iterdir())[1]
    data = bytearray(victim.read_bytes())
    data[-20] ^= 0xFF
    victim.write_bytes(bytes(data))
    with caplog.at_level(logging.ERROR):
        restarted = make(tmp_path)
    assert "checksum mismatch" in caplog.text and victim.name in caplog.text
    assert (tmp_path / "corrupt" / victim.name).exists() and not victim.exists()
    stats = restarted.stats()
    assert stats["corrupt_files"] == 1 and stats["episodes"] == 2
    markers = [restarted.tables["main"].episode(k)["state"][0, 0]
               for k in restarted.tables["main"].keys()]
    assert markers == [0, 2]


def test_a_corrupt_file_can_stop_the_server(tmp_path):
    service = make(tmp_path)
    insert(service, episode(10), 0)
    victim = next((tmp_path / "episodes").iterdir())
    victim.write_bytes(victim.read_bytes()[:100])
    config = ReplayConfig(capacity=100, samples_per_insert=0, on_corrupt="fail")
    with pytest.raises(CorruptFileError, match=victim.name):
        make(tmp_path, config)
    assert victim.exists()


class _FullDisk(io.FileIO):
    """A file on a disk with `room` bytes left: writes past it fail with ENOSPC."""

    room = 500

    def write(self, data):
        if len(data) > self.room:
            super().write(bytes(data[:self.room]))
            raise OSError(errno.ENOSPC, "No space left on device")
        return super().write(data)


def test_a_full_disk_refuses_the_insert_and_the_server_keeps_serving(tmp_path, monkeypatch):
    service = make(tmp_path)
    insert(service, episode(10, marker=1), 1)
    before = service.stats()
    monkeypatch.setattr(episode_io, "open", lambda path, mode: _FullDisk(path, mode),
                        raising=False)
    full = insert(service, episode(10, marker=2), 2)
    assert not full.accepted and "disk full" in full.message and "not acknowledged" in full.message
    chunked = chunks_of(episode(10, marker=3), "actor", 3, chunk_length=5)
    assert not service.insert(chunked[0]).accepted
    assert not list(tmp_path.rglob("*.tmp"))  # no half-written file left behind
    after = service.stats()
    assert after["write_errors"] == 2 and after["episodes"] == before["episodes"] == 1
    assert after["bytes_on_disk"] == before["bytes_on_disk"]
    assert service.sample("main", 2, 3).ready  # still serving
    monkeypatch.undo()  # the disk has room again
    assert insert(service, episode(10, marker=2), 2).accepted
    restarted = make(tmp_path)
    assert_same_contents(service, restarted)
    assert restarted.stats()["episodes"] == 2


def test_another_robots_directory_is_refused(tmp_path):
    make(tmp_path)
    other = bench_spec(state_dim=7, action_dim=2, cameras=0)
    with pytest.raises(DirectoryError, match="another directory"):
        make(tmp_path, spec=other)


def test_leftover_temporary_files_are_removed_and_sizes_add_up(tmp_path):
    service = make(tmp_path)
    for i in range(3):
        insert(service, episode(10, marker=i), i)
    (tmp_path / "episodes" / "ep-000000000009-main.safetensors.tmp").write_bytes(b"half")
    restarted = make(tmp_path)
    assert not list(tmp_path.rglob("*.tmp"))
    on_disk = sum(p.stat().st_size for p in (tmp_path / "episodes").iterdir())
    assert restarted.stats()["bytes_on_disk"] == service.stats()["bytes_on_disk"] == on_disk


def test_a_smaller_capacity_at_restart_evicts_the_oldest(tmp_path, caplog):
    service = make(tmp_path)
    for i in range(4):
        insert(service, episode(20, success=i == 0, marker=i), i)
    insert(service, episode(40, marker=4), 4)
    smaller = ReplayConfig(capacity=30, positive_capacity=100, samples_per_insert=0,
                           min_size_to_sample=1)
    with caplog.at_level(logging.ERROR):
        restarted = make(tmp_path, smaller)
    assert "exceeds the capacity" in caplog.text  # the 40-step episode leaves main
    main = restarted.tables["main"]
    assert [main.episode(k)["state"][0, 0] for k in main.keys()] == [3]
    assert len(restarted.tables["positive"]) == 1  # episode 0 stays positive-only
    names = sorted(p.name for p in (tmp_path / "episodes").iterdir())
    assert names == ["ep-000000000000-positive.safetensors", "ep-000000000003-main.safetensors"]
    again = make(tmp_path, smaller)
    assert_same_contents(restarted, again)
