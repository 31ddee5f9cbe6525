"""The regret study's cell table: one summary row per finished cell with the issue's columns,
and the start, end and gain per variant."""

import csv
import json

from myoe_agent.core.conf.config import config_hash, load_config
from myoe_lab import regret_table


def write_cell(root, agent, seed, first, last, overrides=None, interrupted=False, last_n=100):
    cell = root / "coffee-pull-v3" / agent / f"seed{seed}{'x' if overrides else ''}"
    cell.mkdir(parents=True)
    protocol = {"robot": "metaworld", "task": "coffee-pull-v3", "agent": agent, "seed": seed,
                "preset": "cpu", "recipe": "selfimit", "demo_noise": 0.0, "last_n": last_n,
                "config_overrides": json.dumps(overrides) if overrides else ""}
    (cell / "run.json").write_text(json.dumps({
        "protocol": protocol, "git": "abc123", "success_first_n": first, "success_last_n": last,
        "train_env_steps": 40050, "eval_episodes": 270, "wall_s": 1200.0, "cpu": "Some CPU",
        "precision": "fp32", "threads": 1, "concurrent_cells": 2, "interrupted": interrupted,
        "failed_node": None}))


def test_rows_carry_the_issues_columns_and_the_table_the_gain(tmp_path, capsys):
    write_cell(tmp_path, "myoe", 0, 0.30, 0.50)
    write_cell(tmp_path, "myoe", 1, 0.20, 0.20)
    write_cell(tmp_path, "myoe_noregret", 0, 0.40, 0.30)
    write_cell(tmp_path, "myoe", 0, 0.10, 0.60, overrides={"behaviour.regret_form": "latent"})
    write_cell(tmp_path, "myoe", 2, 0.9, 0.9, interrupted=True)
    assert regret_table.main([str(tmp_path)]) == 0
    with (tmp_path / "summary.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert tuple(rows[0]) == regret_table.SUMMARY_COLUMNS and len(rows) == 4
    plain = [r for r in rows if r["agent"] == "myoe" and r["overrides"] == "{}"]
    assert [r["seed"] for r in plain] == ["0", "1"]
    assert plain[0]["config_sha"] == config_hash(load_config("cpu", "myoe", recipe="selfimit"))
    latent = next(r for r in rows if r["overrides"] != "{}")
    assert json.loads(latent["overrides"]) == {"behaviour.regret_form": "latent"}
    assert latent["config_sha"] != plain[0]["config_sha"]
    table = (tmp_path / "table.md").read_text()
    assert "| coffee-pull-v3 | myoe | 0, 1 | 40050 | 0.25 (0.30, 0.20) | 0.35 (0.50, 0.20) | " \
           "+0.10 (+0.20, +0.00) |" in table
    assert "| myoe [behaviour.regret_form: latent] | 0 | 40050 | 0.10 | 0.60 | +0.50 |" in table
    assert "| myoe_noregret | 0 | 40050 | 0.40 | 0.30 | -0.10 |" in table
    assert "Left out" in table and "seed2" in table
    assert "4 cells" in capsys.readouterr().out


def test_a_cell_of_another_window_and_an_empty_root_are_refused(tmp_path, capsys):
    assert regret_table.main([str(tmp_path)]) == 2
    assert "no finished cell" in capsys.readouterr().err
    write_cell(tmp_path, "myoe", 0, 0.3, 0.5, last_n=20)
    assert regret_table.main([str(tmp_path)]) == 2
    assert "last_n is 20" in capsys.readouterr().err
