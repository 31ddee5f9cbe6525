"""The in-process runner of the evaluation protocol: the graph's schedule and files in one
process."""

import csv
import json

import pytest

from myoe_lab import evaluate, sweep
from myoe_lab.in_process_run import ACTOR


def protocol(tmp_path, **changes) -> evaluate.Protocol:
    values = dict(robot="pointmass", task="reach", agent="myoe", preset="tiny", seed=3,
                  env_steps=600, episode_steps=50, eval_interval=3, eval_episodes=2, last_n=4,
                  config_overrides=json.dumps({"runtime.pretrain_updates": 10}),
                  run_dir=str(tmp_path / "cell"), runner="in_process")
    return evaluate.Protocol(**{**values, **changes})


def test_a_cell_keeps_the_schedule_the_ratio_and_writes_the_graphs_files(tmp_path):
    p = protocol(tmp_path)
    assert evaluate.main(sweep.evaluate_argv(p)[3:]) == 0  # the command line the sweep runs
    run = json.loads((tmp_path / "cell" / "run.json").read_text())
    assert run["runner"] == ACTOR and run["protocol"]["runner"] == "in_process"
    # 12 training episodes of 50 steps; an eval round of 2 after every 3 of them
    assert (run["train_episodes"], run["eval_episodes"], run["train_env_steps"]) == (12, 8, 600)
    # tiny: batch 8 x 16 at train ratio 32 is one update per 4 env steps, all of them done
    assert run["pretrain_updates"] == 10
    assert run["updates"] == 10 + 600 // 4
    assert run["updates_per_env_step"] == run["configured_updates_per_env_step"] == 0.25
    with open(tmp_path / "cell" / "results.csv") as f:
        rows = list(csv.DictReader(f))
    assert [r["mode"] for r in rows[:5]] == ["train"] * 3 + ["eval"] * 2
    assert len({r["episode_id"] for r in rows}) == 20
    assert all(int(r["length"]) == 50 for r in rows)
    # an eval round acts with every update its training episodes paid for
    first_eval = rows[3]
    assert int(first_eval["policy_version"]) == 10 + 150 // 4
    assert run["last_n_episodes"] == 4
    last_evals = [r["success"] == "True" for r in rows if r["mode"] == "eval"][-4:]
    assert run["success_last_n"] == pytest.approx(sum(last_evals) / 4)
    assert (tmp_path / "cell" / "learner_metrics.csv").exists()
    assert len(list((tmp_path / "cell" / "demos").glob("*.safetensors"))) == 5
    assert sweep.cell_state(p) == "done"


def test_a_runner_is_checked_and_part_of_what_a_finished_cell_is(tmp_path):
    with pytest.raises(ValueError, match="runner must be one of graph, in_process"):
        protocol(tmp_path, runner="threads")
    with pytest.raises(ValueError, match="one environment"):
        protocol(tmp_path, num_envs=2)
    p = protocol(tmp_path, runner="graph")
    (tmp_path / "cell").mkdir()
    stored = {k: v for k, v in json.loads(json.dumps(p.__dict__)).items() if k != "runner"}
    # a run.json from before the runner existed is a graph run
    (tmp_path / "cell" / "run.json").write_text(json.dumps(
        {"protocol": stored, "interrupted": False, "failed_node": None}))
    assert sweep.cell_state(p) == "done"
    with pytest.raises(ValueError, match="other settings \\(runner\\)"):
        sweep.cell_state(protocol(tmp_path))
