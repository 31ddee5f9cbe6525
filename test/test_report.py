"""The report script on a small hand-made sweep: table numbers, bold cell, BC floor, plots."""

import json

import numpy as np
import pytest

from myoe_lab import bc_floor, episode_log, report


def write_run(root, task, agent, seed, successes, noise=0.0, robot="metaworld", last_n=4,
              interrupted=False, round_size=2):
    """A run directory: results.csv with 2-episode eval rounds after each train episode, and a
    run.json whose headline is the success over the last `last_n` eval episodes."""
    run_dir = root / task / agent / f"seed{seed}"
    run_dir.mkdir(parents=True)
    rows, steps = [], 0
    for i, success in enumerate(successes):
        if i % round_size == 0:
            steps += 100
            rows.append(episode_log.EpisodeRow("a0/actor", len(rows), "train", 0, 0, steps,
                                               steps, 0, -100.0, False, 100, 0, 0.0))
        rows.append(episode_log.EpisodeRow("a0/actor", len(rows), "eval", 0, 0, steps, steps,
                                           0, -50.0 if success else -150.0, success, 150, 0,
                                           0.0))
    episode_log.write_csv(rows, run_dir / "results.csv")
    rate, count = episode_log.last_n_success(rows, last_n)
    protocol = {"robot": robot, "task": task, "agent": agent, "seed": seed,
                "demo_noise": noise, "last_n": last_n, "eval_episodes": round_size}
    (run_dir / "run.json").write_text(json.dumps({
        "protocol": protocol, "success_last_n": rate, "last_n_episodes": count,
        "train_env_steps": steps, "interrupted": interrupted, "failed_node": None}))
    return run_dir


@pytest.fixture
def sweep(tmp_path):
    root = tmp_path / "sweep"
    # drawer-close: myoe 1.0 and 0.5 (mean 0.75, std 0.25); mbc 0.5 and 0.5
    write_run(root, "drawer-close-v3", "myoe", 0, [False, False, True, True, True, True])
    write_run(root, "drawer-close-v3", "myoe", 1, [False, False, True, False, True, False])
    write_run(root, "drawer-close-v3", "mbc", 0, [True, True, False, False, True, True])
    write_run(root, "drawer-close-v3", "mbc", 1, [False, True, True, False, True, False])
    # reach with noisy demos: mbc wins 0.5 vs myoe 0.25
    write_run(root / "n", "reach-v3", "myoe", 0, [True, False, False, False, True], noise=0.3)
    write_run(root / "n", "reach-v3", "mbc", 0, [False, True, False, True, False], noise=0.3)
    # an interrupted run must not count
    write_run(root / "x", "reach-v3", "myoe", 1, [True] * 6, noise=0.3, interrupted=True)
    # another benchmark gets its own table
    write_run(root, "Lift", "myoe", 0, [True] * 4, robot="robosuite")
    return root


def test_table_numbers_bold_cell_and_left_out_runs(sweep):
    runs = report.find_runs([sweep])
    assert len(runs) == 8
    text = report.tables(runs, {}, ["myoe", "dreamer_bc", "mbc"])
    meta = text[text.index("## Meta-World"):text.index("## robosuite")]
    lines = {ln.split("|")[1].strip(): ln for ln in meta.splitlines() if ln.startswith("| ")}
    assert lines["task"].split("|")[2:4] == [" myoe ", " mbc "]  # order given, absent dropped
    assert "**0.75 ± 0.25**" in lines["drawer-close-v3"]
    assert "| 0.50 ± 0.00 |" in lines["drawer-close-v3"]
    reach = lines["reach-v3+noise0.3"]
    assert "| 0.25 (1) |" in reach and "**0.50 (1)**" in reach  # one seed: no spread shown
    assert "## robosuite" in text and "**1.00**" in text
    assert "Left out" in text and "seed1" in text.split("Left out")[1]


def test_bc_floor_column_from_the_floor_csv(sweep, tmp_path):
    def floor(task, noise, seed, success):
        return bc_floor.FloorResult("metaworld", task, noise, seed, 5, 5, 700, 2000, 50,
                                    success, -90.0, 10.0)

    path = tmp_path / "bc_floor.csv"
    bc_floor.write_csv([floor("drawer-close-v3", 0.0, 0, 1.0),
                        floor("drawer-close-v3", 0.0, 1, 0.9),
                        floor("reach-v3", 0.0, 0, 0.3),
                        floor("reach-v3", 0.3, 0, 0.1)], path)
    cells = report.bc_floor_cells(path)
    assert cells == {"drawer-close-v3": "0.95 ± 0.05", "reach-v3": "0.30 ± 0.00",
                     "reach-v3+noise0.3": "0.10 ± 0.00"}
    text = report.tables(report.find_runs([sweep]), cells, ["myoe", "mbc"])
    assert "| task | BC floor | myoe | mbc |" in text
    assert "| reach-v3+noise0.3 | 0.10 ± 0.00 |" in text


def test_curves_align_seeds_on_training_steps(sweep):
    run = report.read_run(sweep / "drawer-close-v3" / "myoe" / "seed0")
    x, success, returns = report.eval_curve(run)
    np.testing.assert_array_equal(x, [100, 200, 300])
    np.testing.assert_allclose(success, [0.0, 1.0, 1.0])
    np.testing.assert_allclose(returns, [-150.0, -50.0, -50.0])
    grid, mean, low, high = report.seed_band(
        [(np.array([0.0, 10.0]), np.array([0.0, 1.0])),
         (np.array([0.0, 5.0, 20.0]), np.array([1.0, 1.0, 0.0]))], "minmax", points=3)
    np.testing.assert_allclose(grid, [0.0, 5.0, 10.0])  # the range both seeds cover
    np.testing.assert_allclose(low, [0.0, 0.5, 1 - 5 / 15])
    np.testing.assert_allclose(high, [1.0, 1.0, 1.0])
    np.testing.assert_allclose(mean, (low + high) / 2)


def test_main_writes_tables_and_one_png_per_task(sweep, tmp_path):
    out = tmp_path / "out"
    assert report.main([str(sweep), "--out", str(out)]) == 0
    assert "**0.75 ± 0.25**" in (out / "tables.md").read_text()
    pngs = sorted(p.name for p in (out / "curves").glob("*.png"))
    assert pngs == ["Meta-World_drawer-close-v3.png", "Meta-World_reach-v3_noise0.3.png",
                    "robosuite_Lift.png"]
    for name in pngs:
        assert (out / "curves" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_no_runs_is_a_clear_error(tmp_path, capsys):
    assert report.main([str(tmp_path)]) == 2
    assert "no run.json" in capsys.readouterr().err


def test_columns_from_several_sweeps_and_the_tally_against_floor_and_reference(sweep, tmp_path):
    other = tmp_path / "other"  # another option set's sweep: myoe 1.0 on drawer-close, 2 seeds
    write_run(other, "drawer-close-v3", "myoe", 0, [True] * 4)
    write_run(other, "drawer-close-v3", "myoe", 1, [True] * 4)
    write_run(other, "reach-v3", "myoe", 0, [True] * 4, noise=0.3)
    write_run(other, "reach-v3", "mbc", 0, [True] * 4, noise=0.3)  # not asked for: left out
    floor = {"drawer-close-v3": (0.60, 0.1), "reach-v3+noise0.3": (0.10, 0.0)}
    runs = report.column_runs(f"base={sweep}:myoe") + report.column_runs(f"new={other}:myoe") \
        + report.column_runs(f"mbc={sweep}:mbc")
    assert {r.agent for r in runs} == {"base", "new", "mbc"}
    text = report.tables(runs, {}, ["base", "new", "mbc"])
    assert "| task | base | new | mbc |" in text
    assert "| reach-v3+noise0.3 | 0.25 (1) | **1.00 (1)** | 0.50 (1) |" in text
    lines = report.tally(runs, floor, "mbc", ["base", "new", "mbc"]).splitlines()
    # base: drawer-close 0.75 < 0.60 + 0.2, reach 0.25 < 0.30; above mbc (0.50) on drawer-close
    assert lines[1] == ("- `base`: 0.2 or more above the floor on 0 of 2 rows (none); at or "
                        "above `mbc` on 1 of 2 (drawer-close-v3); fewer than 2 seeds on 1 "
                        "(reach-v3+noise0.3)")
    assert lines[2].startswith("- `new`: 0.2 or more above the floor on 2 of 2 rows "
                               "(drawer-close-v3, reach-v3+noise0.3); at or above `mbc` on 2 of 2")
    assert not any(ln.startswith("- `mbc`") for ln in lines)  # the reference has no tally row
    with pytest.raises(ValueError, match="no such column"):
        report.tally(runs, floor, "dreamer_bc", ["base"])
    with pytest.raises(ValueError, match="NAME=PATH"):
        report.column_runs(str(sweep))
    with pytest.raises(ValueError, match="no run of agent"):
        report.column_runs(f"x={sweep}:laifo")


def test_main_with_columns_only_and_a_tally(sweep, tmp_path):
    path = tmp_path / "bc_floor.csv"
    bc_floor.write_csv([bc_floor.FloorResult("metaworld", "drawer-close-v3", 0.0, 0, 5, 5, 700,
                                             2000, 50, 0.5, -90.0, 10.0)], path)
    out = tmp_path / "out"
    assert report.main(["--column", f"a={sweep}:myoe", "--column", f"m={sweep}:mbc",
                        "--bc-floor", str(path), "--tally", "m", "--out", str(out)]) == 0
    text = (out / "tables.md").read_text()
    assert "| task | BC floor | a | m |" in text
    assert "- `a`: 0.2 or more above the floor on 1 of 1 rows (drawer-close-v3)" in text


def test_the_phases_of_in_process_runs_are_tabled_with_the_machine_facts(sweep, tmp_path):
    run = sweep / "drawer-close-v3" / "myoe" / "seed0" / "run.json"
    data = json.loads(run.read_text())
    data.update(wall_s=600.0, phases={"pretrain_s": 60.0, "update_s": 300.0, "env_s": 120.0,
                                      "policy_s": 60.0, "eval_s": 30.0, "replay_s": 12.0,
                                      "other_s": 18.0},
                cpu="Some CPU", precision="fp32", threads=1, concurrent_cells=2)
    run.write_text(json.dumps(data))
    out = tmp_path / "out"
    assert report.main([str(sweep), "--out", str(out)]) == 0
    text = (out / "tables.md").read_text()
    assert "## Where the time went" in text
    row = next(line for line in text.splitlines() if line.startswith("| drawer-close-v3 myoe "
                                                                      "seed 0"))
    assert "| 10.0 | 1.0 (10%) | 5.0 (50%) | 2.0 (20%) |" in row
    assert row.endswith("| Some CPU | fp32 | 1 | 2 |")
    assert text.count("seed 1 |") == 0  # runs without phases (the graph's) are not listed
    assert report.phase_table([report.read_run(sweep / "Lift" / "myoe" / "seed0")]) == ""
