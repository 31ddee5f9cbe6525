"""Sweep grids: parsing, cells and their directories, resuming, re-running bad cells, dry run."""

import argparse
import dataclasses
import json
import os
import signal
import sys
from pathlib import Path

import pytest
import yaml

from myoe_agent.core.conf.config import load_config
from myoe_lab import cell_time, evaluate, sweep, sweep_estimate, sweep_grid
from myoe_lab.cell_lock import CellLock
from myoe_lab.grid_yaml import load_grid_yaml

GRID = {"name": "t", "agents": ["myoe", "mbc"], "seeds": [0, 1],
        "protocol": {"env_steps": 3000, "minutes": 2, "preset": "tiny"},
        "tasks": ["drawer-close-v3", {"task": "reach-v3", "demo_noise": 0.3}]}


class FakeEvaluate:
    """Stands in for the evaluate subprocess: writes run.json as evaluate does."""

    def __init__(self, fail: set[tuple[str, int]] = frozenset()) -> None:
        self.ran: list[evaluate.Protocol] = []
        self.fail = fail

    def __call__(self, protocol: evaluate.Protocol, on_line) -> int:
        self.ran.append(protocol)
        on_line("[eval] round   1 | success 0.40 | last 5 eval: 0.40 | ...")
        run_dir = Path(protocol.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        failed = (protocol.task, protocol.seed) in self.fail
        stored = dict(dataclasses.asdict(protocol), run_dir=str(run_dir.resolve()))
        (run_dir / "run.json").write_text(json.dumps({
            "protocol": stored, "success_last_n": 0.4, "last_n_episodes": 5,
            "train_env_steps": 3000, "wall_s": 120.0, "interrupted": False,
            "failed_node": "learner" if failed else None}))
        return 1 if failed else 0


def test_grid_cells_labels_and_directories(tmp_path):
    grid = sweep_grid.grid_from_dict(GRID)
    cells = grid.cells()
    assert len(cells) == 2 * 2 * 2
    noisy = [c for c in cells if c.demo_noise]
    assert {c.label for c in noisy} == {"reach-v3+noise0.3"}
    p = grid.protocol_for(noisy[0], tmp_path)
    assert (p.task, p.demo_noise, p.preset, p.env_steps, p.minutes) == (
        "reach-v3", 0.3, "tiny", 3000, 2.0)
    assert p.last_n == sweep_grid.DEFAULT_PROTOCOL["last_n"]  # the CPU-sized default
    assert Path(p.run_dir) == tmp_path / "reach-v3+noise0.3" / "myoe" / "seed0"


@pytest.mark.parametrize("change, message", [
    ({"protocol": {"task": "x"}}, "set per cell"),
    ({"protocol": {"learning_rate": 1}}, "unknown protocol key"),
    ({"protocol": {"env_steps": 0, "minutes": 0}}, "give a budget"),
    ({"protocol": {"env_steps": "lots"}}, "must be of type int"),
    ({"seeds": []}, "no seeds"),
    ({"tasks": [{"name": "reach-v3"}]}, "a task is a name"),
    ({"tasks": ["reach-v3", "reach-v3"]}, "listed twice"),
    ({"colour": "blue"}, "unknown sweep key"),
])
def test_bad_grids_say_what_is_wrong(change, message):
    with pytest.raises(ValueError, match=message):
        sweep_grid.grid_from_dict({**GRID, **change})


def test_evaluate_command_line_gives_back_the_same_protocol(tmp_path):
    grid = sweep_grid.grid_from_dict({**GRID, "protocol": {**GRID["protocol"],
                                                      "cameras": ["corner2"]}})
    protocol = grid.protocol_for(grid.cells()[-1], tmp_path)
    argv = sweep.evaluate_argv(protocol)
    assert argv[1:3] == ["-m", "myoe_lab.evaluate"]
    parser = argparse.ArgumentParser()
    evaluate.add_arguments(parser, evaluate.Protocol(env_steps=1))
    assert evaluate.protocol_from_args(parser.parse_args(argv[3:])) == protocol


def test_config_overrides_may_be_a_mapping(tmp_path):
    overrides = {"runtime.pretrain_updates": 1200, "ssm.preference_core": "separate"}
    grid = sweep_grid.grid_from_dict({**GRID, "protocol": {**GRID["protocol"],
                                                      "config_overrides": overrides}})
    protocol = grid.protocol_for(grid.cells()[0], tmp_path)
    assert json.loads(protocol.config_overrides) == overrides


def test_resume_skips_done_cells_and_reruns_bad_ones(tmp_path):
    grid = sweep_grid.grid_from_dict(GRID)
    fake = FakeEvaluate(fail={("reach-v3", 1)})
    counts = sweep.run_sweep(grid, tmp_path, runner=fake)
    assert counts == {"done": 0, "ran": 8, "failed": 2, "busy": 0}
    assert yaml.safe_load((tmp_path / "sweep.yaml").read_text())["tasks"] == GRID["tasks"]
    # second call: only the two failed cells, from scratch (their old files are gone)
    bad = [Path(p.run_dir) for p in fake.ran if (p.task, p.seed) == ("reach-v3", 1)]
    (bad[0] / "stale-checkpoint").write_text("old")
    again = FakeEvaluate()
    counts = sweep.run_sweep(grid, tmp_path, runner=again)
    assert counts == {"done": 6, "ran": 2, "failed": 0, "busy": 0}
    assert sorted(Path(p.run_dir) for p in again.ran) == sorted(bad)
    assert not (bad[0] / "stale-checkpoint").exists()
    assert sweep.run_sweep(grid, tmp_path, runner=FakeEvaluate())["ran"] == 0


def test_a_cell_another_sweep_runs_is_left_alone(tmp_path):
    grid = sweep_grid.grid_from_dict(GRID)
    cell = grid.cells()[0]
    protocol = grid.protocol_for(cell, tmp_path)
    Path(protocol.run_dir).mkdir(parents=True)  # that sweep's run, not finished yet
    (Path(protocol.run_dir) / "evaluate.log").write_text("round 3 ...")
    lock = tmp_path / sweep.LOCKS / f"{cell.label}-{cell.agent}-seed{cell.seed}.lock"
    with CellLock(lock) as held:  # as the other sweep holds it
        assert held
        fake = FakeEvaluate()
        counts = sweep.run_sweep(grid, tmp_path, runner=fake)
        assert counts == {"done": 0, "ran": 7, "failed": 0, "busy": 1}
        assert protocol.run_dir not in [p.run_dir for p in fake.ran]
        assert (Path(protocol.run_dir) / "evaluate.log").exists()  # not removed as unfinished
        with CellLock(lock) as again:
            assert not again
    counts = sweep.run_sweep(grid, tmp_path, runner=FakeEvaluate())  # released: it runs now
    assert counts == {"done": 7, "ran": 1, "failed": 0, "busy": 0}


def test_interrupted_run_is_not_done_and_other_settings_are_refused(tmp_path):
    grid = sweep_grid.grid_from_dict(GRID)
    sweep.run_sweep(grid, tmp_path, runner=FakeEvaluate())
    protocol = grid.protocol_for(grid.cells()[0], tmp_path)
    path = Path(protocol.run_dir) / "run.json"
    summary = json.loads(path.read_text())
    path.write_text(json.dumps(dict(summary, interrupted=True)))
    assert sweep.cell_state(protocol) == "incomplete: interrupted"
    path.write_text(json.dumps(summary))
    assert sweep.cell_state(protocol) == "done"
    path.unlink()  # a run that crashed before writing run.json left its directory
    assert sweep.cell_state(protocol) == "incomplete: no run.json"
    path.write_text(json.dumps(summary))
    longer = dataclasses.replace(protocol, env_steps=9000)
    with pytest.raises(ValueError, match="other settings \\(env_steps\\)"):
        sweep.cell_state(longer)


def test_dry_run_lists_cells_and_estimates_time(tmp_path):
    grid = sweep_grid.grid_from_dict({**GRID, "agents": ["myoe", "laifo"]})
    sweep.run_sweep(sweep_grid.grid_from_dict({**GRID, "agents": ["myoe"]}), tmp_path,
                    runner=FakeEvaluate())
    # the finished fake runs: 3000 steps in 120 s minus start-up, for myoe only
    rates = sweep.measured_rates(tmp_path)
    assert rates == {"myoe": pytest.approx(3000 / (120 - sweep.STARTUP_S))}
    text = sweep.describe(grid, tmp_path, sweep.plan(grid, tmp_path), 50.0, rates,
                          {"myoe", "mbc"})
    lines = text.splitlines()
    assert len(lines) == 1 + 8 + 1
    assert sum("done" in ln for ln in lines[1:-1]) == 4
    assert sum("will fail" in ln for ln in lines) == 4  # laifo does not exist yet
    # 4 laifo cells to run at the default rate: min(2 min, start-up + 3000 / 50) + stop
    per_cell = min(120.0, sweep.STARTUP_S + 3000 / 50.0) + sweep.STOP_S
    assert lines[-1].startswith("to run: 4 cells, estimated ")
    assert sweep.format_duration(4 * per_cell) in lines[-1]
    assert "myoe 38, laifo 50 (measured; default 50)" in lines[-1]


def test_command_line_overrides_the_yaml(tmp_path):
    config = tmp_path / "grid.yaml"
    config.write_text(yaml.safe_dump(GRID))
    parser_args = argparse.Namespace(
        config=str(config), name="cli", tasks=None, agents=["mbc"], seeds=None,
        demo_noise=0.5, env_steps=None, minutes=1.0, preset=None, recipe="paper", robot=None,
        device=None, last_n=None, episode_steps=None)
    grid = sweep.grid_from_args(parser_args)
    assert grid.name == "cli" and grid.agents == ["mbc"] and grid.seeds == [0, 1]
    assert grid.tasks == [("drawer-close-v3", 0.5), ("reach-v3", 0.5)]
    assert grid.protocol["minutes"] == 1.0 and grid.protocol["env_steps"] == 3000
    assert grid.protocol["recipe"] == "paper"


def test_tasks_on_the_command_line_take_row_labels(tmp_path):
    config = tmp_path / "grid.yaml"
    config.write_text(yaml.safe_dump(GRID))
    args = dict(config=str(config), name=None, agents=None, seeds=None, demo_noise=None,
                env_steps=None, minutes=None, preset=None, recipe=None, robot=None, device=None,
                last_n=None, episode_steps=None)
    grid = sweep.grid_from_args(argparse.Namespace(**args, tasks=["reach-v3+noise0.3",
                                                                   "drawer-close-v3"]))
    assert grid.tasks == [("reach-v3", 0.3), ("drawer-close-v3", 0.0)]
    assert [c.label for c in grid.cells()][0] == "reach-v3+noise0.3"  # the row it names
    grid = sweep.grid_from_args(argparse.Namespace(**{**args, "demo_noise": 0.3},
                                                   tasks=["reach-v3+noise0.3", "push-v3"]))
    assert grid.tasks == [("reach-v3", 0.3), ("push-v3", 0.3)]
    with pytest.raises(ValueError, match="--demo-noise says 0.5"):
        sweep.grid_from_args(argparse.Namespace(**{**args, "demo_noise": 0.5},
                                                tasks=["reach-v3+noise0.3"]))
    with pytest.raises(ValueError, match="not a number"):
        sweep.grid_from_args(argparse.Namespace(**args, tasks=["reach-v3+noisex"]))


def test_shipped_metaworld_grid():
    path = Path(__file__).parents[1] / "src/myoe_lab/config/sweep_metaworld.yaml"
    grid = sweep_grid.grid_from_dict(yaml.safe_load(path.read_text()))
    assert len({task for task, _ in grid.tasks}) >= 6
    assert sum(noise > 0 for _, noise in grid.tasks) >= 2
    assert {"myoe", "dreamer_bc", "mbc", "ppo_bc"} <= set(grid.agents)
    assert len(grid.seeds) >= 2



CHILD = """
import signal, sys, time
from pathlib import Path
def stop(*_):
    Path(sys.argv[1], "run.json").write_text("{}")  # what evaluate writes when told to stop
    print("stopped", flush=True)
    sys.exit(0)
signal.signal(signal.SIGTERM, stop)
print("round 1", flush=True)
time.sleep(60)
"""


def test_sigterm_to_the_sweep_lets_the_running_cell_write_its_results(tmp_path):
    grid = sweep_grid.grid_from_dict(GRID)
    protocol = grid.protocol_for(grid.cells()[0], tmp_path)
    lines = []

    def on_line(line: str) -> None:
        lines.append(line)
        if line == "round 1":  # as `kill <sweep>` would, while the cell runs
            os.kill(os.getpid(), signal.SIGTERM)

    argv = [sys.executable, "-c", CHILD, protocol.run_dir]
    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):  # the sweep then stops as on Ctrl-C
        sweep.run_subprocess(protocol, on_line, argv=argv)
    assert lines == ["round 1", "stopped"]
    assert (Path(protocol.run_dir) / "run.json").exists()
    # the log holds every line, written as it came
    assert (Path(protocol.run_dir) / "evaluate.log").read_text() == "round 1\nstopped\n"
    assert signal.getsignal(signal.SIGTERM) == before  # the sweep's handler is gone again


def test_a_variant_grid_states_only_what_it_changes_on_its_base(tmp_path):
    base = dict(GRID, protocol=dict(GRID["protocol"], config_overrides={"a.b": 1, "c.d": 2}))
    (tmp_path / "base.yaml").write_text(yaml.safe_dump(base))
    (tmp_path / "variant.yaml").write_text(yaml.safe_dump(
        {"base": "base.yaml", "name": "variant", "agents": ["mbc"],
         "protocol": {"minutes": 9.0, "config_overrides": {"c.d": 3, "e.f": 4}}}))
    data = load_grid_yaml(tmp_path / "variant.yaml", sweep_grid.resolve_config)
    grid = sweep_grid.grid_from_dict(data)
    assert grid.name == "variant" and grid.agents == ["mbc"]           # replaced
    assert grid.seeds == GRID["seeds"] and len(grid.tasks) == len(GRID["tasks"])  # inherited
    assert grid.protocol["minutes"] == 9.0
    assert grid.protocol["env_steps"] == GRID["protocol"]["env_steps"]
    assert grid.protocol["config_overrides"] == {"a.b": 1, "c.d": 3, "e.f": 4}
    (tmp_path / "base.yaml").write_text(yaml.safe_dump({"base": "variant.yaml", **GRID}))
    with pytest.raises(ValueError, match="cycle"):
        load_grid_yaml(tmp_path / "variant.yaml", sweep_grid.resolve_config)


def test_shipped_selfimit_grid_is_the_100k_grid_with_the_positive_mask():
    config = Path(__file__).parents[1] / "src/myoe_lab/config"
    table_yaml = (config / "sweep_metaworld_100k.yaml").read_text()
    table = sweep_grid.grid_from_dict(yaml.safe_load(table_yaml))
    variant = sweep_grid.grid_from_dict(
        load_grid_yaml(config / "sweep_metaworld_100k_selfimit.yaml", sweep_grid.resolve_config))
    assert variant.tasks == table.tasks and variant.seeds == table.seeds
    overrides = dict(variant.protocol["config_overrides"])
    assert overrides.pop("behaviour.expert_mask") == "positive"
    assert overrides == table.protocol["config_overrides"]
    assert {k: v for k, v in variant.protocol.items() if k != "config_overrides"} == \
        {k: v for k, v in table.protocol.items() if k != "config_overrides"}


@pytest.mark.parametrize("name, base, option, value, agents", [
    ("selfimit_clip", "selfimit", "behaviour.expert_clip", True, ["myoe"]),
    ("selfimit_drawn", "selfimit", "behaviour.expert_drawn", True, ["myoe", "dreamer_bc"]),
    ("selfimit_drawn_nll", "selfimit_drawn", "behaviour.expert_loss", "nll",
     ["myoe", "dreamer_bc"]),
])
def test_shipped_100k_variants_add_one_option_to_their_base_grid(name, base, option, value,
                                                                 agents):
    config = Path(__file__).parents[1] / "src/myoe_lab/config"
    parent = sweep_grid.grid_from_dict(load_grid_yaml(
        config / f"sweep_metaworld_100k_{base}.yaml", sweep_grid.resolve_config))
    variant = sweep_grid.grid_from_dict(load_grid_yaml(
        config / f"sweep_metaworld_100k_{name}.yaml", sweep_grid.resolve_config))
    assert variant.tasks == parent.tasks and variant.seeds == parent.seeds
    assert list(variant.agents) == agents
    overrides = dict(variant.protocol["config_overrides"])
    popped = overrides.pop(option)
    assert popped == value and type(popped) is type(value)
    assert overrides == parent.protocol["config_overrides"]
    built = load_config("cpu", "myoe", variant.protocol["config_overrides"],  # a valid one
                        recipe=variant.protocol["recipe"]).to_dict()
    for key, wanted in variant.protocol["config_overrides"].items():  # each lands as given
        group, field = key.split(".")
        assert built[group][field] == wanted, key


def test_the_estimate_of_an_in_process_cell_is_the_cell_time_model_of_its_finished_ones(
        tmp_path, capsys):
    """A finished in-process cell with its phases predicts the cells of the same agent and
    config still to run (another task too); an agent with none falls back to steps/s."""
    grid = sweep_grid.grid_from_dict({
        "name": "t", "agents": ["myoe", "mbc"], "seeds": [0, 1],
        "protocol": {"env_steps": 600, "minutes": 60, "episode_steps": 50, "eval_interval": 3,
                     "eval_episodes": 2, "preset": "tiny", "runner": "in_process"},
        "tasks": ["reach-v3", "drawer-close-v3"]})
    def cell(task, agent, seed=0):
        return grid.protocol_for(next(c for c in grid.cells() if (c.task, c.agent, c.seed) == (
            task, agent, seed)), tmp_path)

    done = cell("reach-v3", "myoe")
    Path(done.run_dir).mkdir(parents=True)
    phases = {"pretrain_s": 10.0, "update_s": 150.0, "env_s": 6.0, "policy_s": 6.0,
              "eval_s": 8.0, "replay_s": 1.5, "other_s": 0.6}
    run = {"protocol": dataclasses.asdict(done), "phases": phases, "wall_s": 182.1,
           "pretrain_updates": 10, "updates": 160, "train_env_steps": 600,
           "eval_env_steps": 400, "configured_updates_per_env_step": 0.25,
           "train_episodes": 12, "eval_episodes": 8, "success_last_n": 0.5,
           "last_n_episodes": 4, "failed_node": "", "interrupted": False}
    (Path(done.run_dir) / "run.json").write_text(json.dumps(run))
    models = cell_time.finished_runs(tmp_path)
    other_task = cell("drawer-close-v3", "myoe")
    assert sweep.estimate(other_task, models, 50.0) == (
        pytest.approx(sum(phases.values()) + sweep.STOP_S), " (cell-time model)")
    longer = dataclasses.replace(other_task, env_steps=1200)  # twice the counts but pretraining
    assert sweep.estimate(longer, models, 50.0)[0] == pytest.approx(
        2 * sum(phases.values()) - phases["pretrain_s"] + sweep.STOP_S)
    mbc = cell("reach-v3", "mbc")
    assert sweep.estimate(mbc, models, 50.0) == (
        sweep_estimate.estimate_s(mbc, 50.0), "")
    text = sweep.describe(grid, tmp_path, sweep.plan(grid, tmp_path), 50.0)
    assert text.count("(cell-time model)") == 3  # myoe's three other cells
    on_another_robot = dataclasses.replace(other_task, robot="pointmass")
    assert cell_time.predict_cell(on_another_robot, models) is None
    with pytest.raises(SystemExit):
        sweep.main(["--jobs", "-1", "--name", "t", "--tasks", "reach-v3", "--agents", "myoe",
                    "--seeds", "0", "--env-steps", "600", "--root", str(tmp_path), "--dry-run"])


def test_jobs_run_cells_side_by_side_each_in_a_ros_domain_of_its_own(tmp_path):
    """Two cells at a time: every cell runs once, two at once, never two in one domain."""
    import threading

    grid = sweep_grid.grid_from_dict(GRID)  # 8 cells
    lock, now, seen = threading.Lock(), {}, []
    both = threading.Barrier(2, timeout=30)

    class SideBySide(FakeEvaluate):
        def __call__(self, protocol, on_line, domain=None):
            with lock:
                now[protocol.run_dir] = domain
                seen.append((len(now), sorted(now.values())))
            if len(seen) <= 2:
                both.wait()  # the first two cells are under way together
            code = super().__call__(protocol, on_line)
            with lock:
                del now[protocol.run_dir]
            return code

    fake = SideBySide()
    counts = sweep.run_sweep(grid, tmp_path, runner=fake, jobs=2)
    assert counts == {"done": 0, "ran": 8, "failed": 0, "busy": 0}
    assert len({p.run_dir for p in fake.ran}) == 8
    assert max(n for n, _ in seen) == 2
    assert all(len(set(domains)) == len(domains) for _, domains in seen), "a domain each"
    assert all(sweep.cell_state(p) == "done" for p in fake.ran)


def test_sigterm_to_a_sweep_of_side_by_side_cells_reaches_each_and_starts_no_other(tmp_path):
    import threading

    grid = sweep_grid.grid_from_dict(GRID)  # 8 cells
    started, lock = [], threading.Lock()

    def on_line(line: str) -> None:
        with lock:
            started.append(line)
            if line == "round 1" and started.count("round 1") == 2:  # both running: once,
                os.kill(os.getpid(), signal.SIGTERM)  # as `kill <sweep>` would

    def runner(protocol, _on_line, domain=None):  # evaluate's stop: run.json marked interrupted
        stored = json.dumps({"protocol": dataclasses.asdict(protocol), "interrupted": True,
                             "last_n_episodes": 0, "success_last_n": 0.0, "train_env_steps": 0,
                             "wall_s": 1.0})
        child = CHILD.replace('write_text("{}")', f"write_text({stored!r})")
        return sweep.run_subprocess(protocol, on_line, domain=domain,
                                    argv=[sys.executable, "-c", child, protocol.run_dir])

    before = signal.getsignal(signal.SIGTERM)
    with pytest.raises(KeyboardInterrupt):
        sweep.run_sweep(grid, tmp_path, runner=runner, jobs=2)
    assert started.count("round 1") == 2 and started.count("stopped") == 2
    written = sorted(tmp_path.rglob("run.json"))
    assert len(written) == 2, "each running cell wrote its results; no other cell started"
    assert all(json.loads(w.read_text())["interrupted"] for w in written)
    assert signal.getsignal(signal.SIGTERM) == before
