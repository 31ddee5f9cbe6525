"""The in-process runner of the evaluation protocol: the graph's schedule and files in one
process."""

import csv
import json
import subprocess
import sys

import pytest

from myoe_lab import cell_time, evaluate, regret_probe, sweep
from myoe_lab.in_process_run import ACTOR
from myoe_lab.run_facts import PHASES, PhaseClock, RunningCells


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
    # what the figures depend on, and where the time went
    assert set(run["phases"]) == set(PHASES)
    assert all(v >= 0 for v in run["phases"].values())
    assert run["phases"]["pretrain_s"] > 0 and run["phases"]["update_s"] > 0
    assert run["phases"]["env_s"] > 0 and run["phases"]["policy_s"] > 0
    assert run["phases"]["eval_s"] > 0 and run["phases"]["replay_s"] > 0
    assert sum(run["phases"].values()) == pytest.approx(run["wall_s"], rel=0.2, abs=3.0)
    assert run["precision"] == "fp32" and run["threads"] >= 1  # tiny: autocast none
    assert run["cpu"] and run["concurrent_cells"] >= 1
    assert run["eval_env_steps"] == 8 * 50
    evals = [r["success"] == "True" for r in rows if r["mode"] == "eval"]
    assert run["success_first_n"] == pytest.approx(sum(evals[:4]) / 4)
    assert [int(r["train_env_steps"]) for r in rows[:5]] == [50, 100, 150, 150, 150]
    assert [int(r["eval_env_steps"]) for r in rows[:5]] == [0, 0, 0, 50, 100]
    # the cell-time model counts what the runner did from the protocol alone, and its rates
    # give back the cell's own phases
    size = cell_time.CellSize.of_protocol(p, run["configured_updates_per_env_step"],
                                          run["pretrain_updates"])
    assert size == cell_time.CellSize.of_run(run) == cell_time.CellSize(10, 150, 600, 400)
    predicted = cell_time.predict(cell_time.rates([run]), size)
    assert predicted == pytest.approx(run["phases"], abs=1e-6)
    assert cell_time.bound(predicted) == max(run["phases"], key=run["phases"].get)
    assert cell_time.main([str(tmp_path / "cell"), "--env-steps", "1200"]) == 0


def test_keep_model_leaves_the_final_checkpoint_and_the_replay(tmp_path):
    from myoe_agent.core.runtime.agent import Agent
    from myoe_sim_bridge.envs.registry import make_env
    p = protocol(tmp_path, env_steps=100, keep_model=True)
    assert evaluate.main(sweep.evaluate_argv(p)[3:]) == 0
    cell = tmp_path / "cell"
    run = json.loads((cell / "run.json").read_text())
    spec = make_env("pointmass", "reach", max_episode_steps=50).spec
    agent = Agent.load_checkpoint(cell / "agent.safetensors", spec)
    assert agent.step == run["updates"]
    assert len(list((cell / "replay").rglob("*.safetensors"))) >= 2  # the train episodes
    # what the regret probe reads: it imagines from the replay with the kept model
    assert regret_probe.main([str(cell), "--batches", "2", "--summary",
                              str(tmp_path / "probe.csv")]) == 0
    probe = json.loads((cell / "regret_probe.json").read_text())
    assert probe["updates"] == run["updates"] and probe["batches"] == 2
    assert probe["reroll_error"] < 1e-4 and probe["regret_form"] == "reward"
    assert probe["figures"]["regret_reward"]["std"] > 0
    assert (tmp_path / "probe.csv").read_text().count("\n") == 2  # header and the cell
    assert regret_probe.main([str(tmp_path)]) == 1  # no model kept there: said, not raised
    with pytest.raises(ValueError, match="keep_model is for the in_process runner"):
        protocol(tmp_path, keep_model=True, runner="graph")


def test_running_cells_count_live_processes_only(tmp_path):
    with RunningCells(tmp_path) as cells:
        assert cells.count() == 1 and cells.peak == 1
        (tmp_path / "999999999").write_text("gone")  # a run that died without removing itself
        other = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(30)"])
        try:
            (tmp_path / str(other.pid)).write_text("")
            assert cells.sample() == 2
        finally:
            other.kill()
            other.wait()
        assert cells.count() == 1 and not (tmp_path / "999999999").exists()
        assert cells.peak == 2
    assert not list(tmp_path.iterdir())


def test_phase_clock_counts_nested_phases_once():
    ticks = iter([0.0, 1.0, 3.0, 7.0, 8.0, 10.0])  # start, update in, replay in/out, out, end
    clock = PhaseClock(now=lambda: next(ticks))
    with clock.phase("update_s"):
        with clock.phase("replay_s"):
            pass
    assert clock.summary() == {**dict.fromkeys(PHASES, 0.0), "update_s": 3.0, "replay_s": 4.0,
                               "other_s": 3.0}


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


def test_eval_envs_play_each_round_as_one_batch_on_the_same_schedule(tmp_path):
    """eval_envs 2: the rounds of 2 run side by side on envs of their own; the schedule, the
    counts and the updates are the default's, and the training episodes before the first
    round are the same episodes (the eval envs take nothing from the training env)."""
    plain = protocol(tmp_path, env_steps=650)  # 13 episodes: the last one's updates unpaid
    batched = protocol(tmp_path, env_steps=650, eval_envs=2, run_dir=str(tmp_path / "batched"))
    for p in (plain, batched):
        assert evaluate.main(sweep.evaluate_argv(p)[3:]) == 0
    runs, rows = [], []
    for name in ("cell", "batched"):
        runs.append(json.loads((tmp_path / name / "run.json").read_text()))
        with open(tmp_path / name / "results.csv") as f:
            rows.append(list(csv.DictReader(f)))
    keys = ("train_episodes", "eval_episodes", "train_env_steps", "eval_env_steps", "updates")
    assert [runs[1][k] for k in keys] == [runs[0][k] for k in keys] == [13, 8, 650, 400, 160]
    for p, run in zip((plain, batched), runs):  # the cell-time model's counts, a remainder too
        assert cell_time.CellSize.of_protocol(p, 0.25, 10) == cell_time.CellSize.of_run(run)
    assert runs[1]["protocol"]["eval_envs"] == 2 and runs[0]["protocol"]["eval_envs"] == 0
    assert [r["mode"] for r in rows[1]] == [r["mode"] for r in rows[0]]
    assert [r["episode_id"] for r in rows[1]] == [r["episode_id"] for r in rows[0]]
    same = ("episode_return", "success", "length", "policy_version")
    assert [[r[k] for k in same] for r in rows[1][:3]] == [[r[k] for k in same]
                                                          for r in rows[0][:3]]
    assert [int(r["eval_env_steps"]) for r in rows[1][:5]] == [0, 0, 0, 50, 100]
    assert int(rows[1][3]["policy_version"]) == 10 + 150 // 4
    with pytest.raises(ValueError, match="eval_envs"):
        protocol(tmp_path, eval_envs=2, runner="graph")


@pytest.mark.parametrize("env_steps, interval, expected", [
    (600, 3, (150, 600, 400)),  # 12 episodes: a round after the last, every update paid
    (650, 3, (150, 650, 400)),  # 13: no round after the 13th, so its updates are not paid
    (700, 3, (162, 700, 400)),  # 14 (whole episodes): 13 paid, 162.5 updates owed, 162 done
    (750, 3, (187, 750, 500)),  # 15: a fifth round, all paid
])
def test_the_cell_time_model_counts_whole_episodes_and_the_updates_paid(tmp_path, env_steps,
                                                                        interval, expected):
    p = protocol(tmp_path, env_steps=env_steps, eval_interval=interval)
    size = cell_time.CellSize.of_protocol(p, 0.25, 10)
    assert (size.online_updates, size.train_env_steps, size.eval_env_steps) == expected
