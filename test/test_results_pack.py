"""myoe_lab pack_results: a grid's per-episode files in one archive, read back as if unpacked."""

from __future__ import annotations

import json

import pytest

from myoe_lab import episode_log, results_pack
from myoe_lab.episode_log import EpisodeRow


def cell(root, name, success):
    d = root / name
    d.mkdir(parents=True)
    (d / "run.json").write_text(json.dumps({"success_last_n": success}))
    rows = [EpisodeRow("a", i, "eval", 1, i + 1, 150 * (i + 1), 150, 150 * (i + 1), 1.0,
                       bool(i % 2) == success, 150, 3, 0.5) for i in range(4)]
    episode_log.write_csv(rows, d / "results.csv")
    (d / "evaluate.log").write_text(f"log of {name}\n")
    return d, rows


def test_packed_cells_read_back_alike_and_the_pack_is_deterministic(tmp_path):
    grid = tmp_path / "grid"
    a, rows_a = cell(grid, "task/myoe/seed0", True)
    b, rows_b = cell(grid, "task/myoe/seed1", False)
    assert results_pack.main([str(grid)]) == 0
    pack = grid / results_pack.PACK
    assert sorted(p.name for p in a.iterdir()) == ["run.json"], "only the summary stays"
    assert episode_log.read_csv(a / "results.csv") == rows_a
    assert episode_log.read_csv(b / "results.csv") == rows_b
    assert results_pack.open_text(b / "evaluate.log").read() == "log of task/myoe/seed1\n"
    first = pack.read_bytes()
    # a new cell later: added to the pack, the others kept, the same bytes for the same files
    c, rows_c = cell(grid, "task/myoe/seed2", True)
    assert results_pack.pack(grid) == (1, 2)
    assert episode_log.read_csv(c / "results.csv") == rows_c
    assert episode_log.read_csv(a / "results.csv") == rows_a
    again = tmp_path / "again"
    cell(again, "task/myoe/seed0", True)
    cell(again, "task/myoe/seed1", False)
    results_pack.pack(again)
    assert (again / results_pack.PACK).read_bytes() == first
    assert results_pack.pack(grid) == (0, 0), "nothing left to pack"
    with pytest.raises(FileNotFoundError, match="neither there nor in an episodes.tar.gz"):
        results_pack.open_text(grid / "task/myoe/seed9/results.csv")
