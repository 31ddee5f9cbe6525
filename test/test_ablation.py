"""The ablation tool: named variants learned in-process, one JSON per cell, resumable, a table."""

import json

import pytest

from myoe_lab import ablation

CONFIG = """
recipe: bootstrap
preset: tiny
robot: pointmass
tasks: [reach]
seeds: [0]
env_steps: 60
episode_steps: 20
eval_every: 1
pretrain_eval: 2
last_n: 3
window: 2
variants:
  short_pretrain: {runtime.pretrain_updates: 4}
  no_pretrain: {runtime.pretrain_updates: 0}
  mbc: {agent: mbc, runtime.pretrain_updates: 4}
"""


def test_cells_run_once_and_make_a_table(tmp_path, capsys):
    config = tmp_path / "ablation.yaml"
    config.write_text(CONFIG)
    out = tmp_path / "out"
    assert ablation.main(["--config", str(config), "--out", str(out), "--variants", "mbc"]) == 0
    assert [p.stem for p in out.glob("*.json")] == ["mbc-reach-seed0"]
    assert ablation.main(["--config", str(config), "--out", str(out)]) == 0
    cells = {p.stem: json.loads(p.read_text()) for p in out.glob("*.json")}
    assert set(cells) == {"short_pretrain-reach-seed0", "no_pretrain-reach-seed0",
                          "mbc-reach-seed0"}
    assert cells["mbc-reach-seed0"]["agent"] == "mbc"
    short, none = cells["short_pretrain-reach-seed0"], cells["no_pretrain-reach-seed0"]
    assert short["env_steps"] >= 60 and short["updates"] > none["updates"] >= 1
    assert short["pretrain_eval"] is not None and none["pretrain_eval"] is None
    assert short["overrides"] == {"runtime.pretrain_updates": 4}
    table = (out / "table.md").read_text()
    row = "| short_pretrain | myoe | bootstrap | runtime.pretrain_updates=4 | reach | 0 |"
    assert row in table
    capsys.readouterr()
    assert ablation.main(["--config", str(config), "--out", str(out)]) == 0
    assert "3 cells, 3 done, 0 to run" in capsys.readouterr().out


def test_a_config_without_tasks_or_with_unknown_keys_is_refused(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("variants: {a: {}}\n")
    with pytest.raises(SystemExit):
        ablation.main(["--config", str(bad)])
    bad.write_text("tasks: [reach]\nvariants: {a: {}}\nsteps: 5\n")
    with pytest.raises(ValueError, match="unknown keys"):
        ablation.load_settings(str(bad))
