"""The real-arm cells (issue 31): the protocol's driven robots run what their bringup files run,
an episode budget with the headline over the training episodes, shaking demos, the main job's
real-arm tasks, the table tool, and one short PX100 cell through the driver on the twin's bus."""

from __future__ import annotations

import csv
import json
import types
from pathlib import Path

import numpy as np
import pytest
import yaml
from ament_index_python.packages import get_package_share_directory

from myoe_agent.core.data import episode_io
from myoe_lab import aggregate, evaluate, main_job, real_arm_table, sweep
from myoe_lab.expert_demos import prepare_demos
from myoe_lab.protocol import Protocol
from myoe_lab.run_record import Progress, write_results

PAPER_CELL = dict(episodes=125, eval_interval=0, last_n=20, episode_steps=10, demos=5,
                  demo_shaking=0.15)


def bringup(package: str, name: str) -> dict:
    path = Path(get_package_share_directory(package)) / "config" / name
    return yaml.safe_load(path.read_text())


@pytest.mark.parametrize("robot,package,bringup_file", [
    ("sevenbot", "myoe_7bot_driver", "bringup_sevenbot_reach.yaml"),
    ("px100", "myoe_px100_driver", "bringup_px100_block_picking.yaml")])
def test_a_driven_robot_runs_its_bringup_files_robot(robot, package, bringup_file, tmp_path):
    task = "reach" if robot == "sevenbot" else "px100-block-picking"
    p = Protocol(robot=robot, task=task, **PAPER_CELL)
    config = evaluate.graph_config(p, tmp_path, tmp_path / "demos")
    shipped = bringup(package, bringup_file)
    params = config["robot"]["parameters"]
    for key, value in shipped["robot"]["parameters"].items():
        if key not in ("port", "emulate"):  # the device: emulated here
            assert params[key] == value, key
    if robot == "sevenbot":
        assert (config["robot"]["package"], config["robot"]["executable"]) == (
            "myoe_7bot_driver", "sevenbot_driver") and params["emulate"] is True
    else:  # the switch the bringup file's comment names: the same driver on the twin's bus
        assert (config["robot"]["package"], config["robot"]["executable"]) == (
            "myoe_sim_bridge", "px100_twin_driver")
        assert "--set robot.executable=px100_twin_driver" in (
            Path(get_package_share_directory(package)) / "config" / bringup_file).read_text()
    # the bringup's episode budget and no evaluation rounds
    assert config["actor"]["parameters"]["max_episodes"] == 125 == \
        shipped["actor"]["parameters"]["max_episodes"]
    assert config["actor"]["parameters"]["eval_interval"] == 0 == \
        shipped["actor"]["parameters"]["eval_interval"]


def test_the_protocol_takes_an_episode_budget_and_refuses_what_a_driver_cannot_do():
    p = Protocol(robot="px100", task="px100-block-picking", **PAPER_CELL)
    assert p.train_episodes == 125 and p.headline_mode == "train"
    assert Protocol(env_steps=3000).headline_mode == "eval"
    with pytest.raises(ValueError, match="give a budget"):
        Protocol(robot="px100", task="px100-block-picking", eval_interval=0)
    with pytest.raises(ValueError, match="graph runner only"):
        Protocol(robot="sevenbot", task="reach", episodes=5, runner="in_process")
    with pytest.raises(ValueError, match="no cameras"):
        Protocol(robot="px100", task="px100-block-picking", episodes=5, cameras=("front",))
    with pytest.raises(ValueError, match="demo_shaking"):
        Protocol(env_steps=100, demo_shaking=0.1)  # Meta-World's experts do not shake
    with pytest.raises(ValueError, match="evaluation rounds"):
        Protocol(episodes=5, eval_interval=0, eval_schedule="ends")


def result(mode: str, success: bool, ret: float, n: int) -> types.SimpleNamespace:
    return types.SimpleNamespace(actor="a0", episode_id=n, mode=mode, train_episodes=n,
                                 eval_episodes=0, env_steps=10 * n, episode_return=ret,
                                 success=success, length=10, policy_version=1)


def test_without_rounds_the_budget_counts_episodes_and_the_headline_reads_them(tmp_path):
    p = Protocol(episodes=30, eval_interval=0, last_n=20, episode_steps=10)
    progress = Progress(p)
    for n in range(1, 31):  # the first 10 fail, then every other one succeeds
        assert not progress.budget_spent()
        success = n > 10 and n % 2 == 0
        progress.on_result(result("train", success, -2.0 if success else -10.0, n))
    assert progress.budget_spent() and progress.train_episodes == 30
    summary = write_results(p, tmp_path, progress, None, {}, False)
    assert summary["headline_mode"] == "train" and summary["last_n_episodes"] == 20
    assert summary["success_last_n"] == 0.5  # episodes 11-30
    assert summary["return_last_n"] == pytest.approx((10 * -2.0 + 10 * -10.0) / 20)
    assert summary["success_first_n"] == pytest.approx(5 / 20)  # episodes 1-20


def test_px100_demos_are_the_twins_shaking_expert(tmp_path):
    shaken = prepare_demos("px100", "px100-block-picking", tmp_path / "shaken", count=2,
                           seed=3, shaking=0.15)
    calm = prepare_demos("px100_twin", "px100-block-picking", tmp_path / "calm", count=2,
                         seed=3, max_episode_steps=10)
    for i in range(2):
        columns, meta = episode_io.load_episode(shaken / f"demo-{i:03d}.safetensors")
        calm_columns, _ = episode_io.load_episode(calm / f"demo-{i:03d}.safetensors")
        assert meta["robot"] == "px100_twin" and len(columns["reward"]) == 11  # 10 actions
        assert meta["expert_options"] == {"shake_amplitude": 0.15, "shake_hz": 0.3}
        # the same seeded block, but the shaken arm's targets differ where it shakes
        assert not np.allclose(columns["action"], calm_columns["action"])


def test_the_main_job_runs_the_experiments_myoe_cell_for_a_real_arm_task():
    protocol = main_job.protocol_from_argv
    p = protocol(["--task", "px100-block-picking"])
    assert (p.robot, p.task, p.agent) == ("px100", "px100-block-picking", "myoe")
    assert (p.episodes, p.eval_interval, p.last_n, p.demos, p.demo_shaking, p.minutes) == (
        125, 0, 20, 5, 0.15, 0.0)
    assert json.loads(p.config_overrides) == {}  # the shipped defaults
    grid = yaml.safe_load((Path(get_package_share_directory("myoe_lab")) / "config" /
                           "sweep_real_arm_px100.yaml").read_text())
    for key, value in grid["protocol"].items():
        assert getattr(p, key) == value, key  # the grid's MYOE cell
    p = protocol(["--task", "sevenbot-reach", "--episodes", "3"])
    assert (p.robot, p.task, p.episodes) == ("sevenbot", "reach", 3)  # an option still wins
    assert protocol([]).robot == "metaworld"


def test_a_run_that_stopped_short_of_its_episodes_is_not_done(tmp_path):
    p = Protocol(robot="px100", task="px100-block-picking", run_dir=str(tmp_path), **PAPER_CELL)
    (tmp_path / "run.json").write_text(json.dumps({
        "protocol": json.loads(json.dumps(p.__dict__)), "train_episodes": 40,
        "interrupted": False, "failed_node": None}))
    assert sweep.cell_state(p) == "incomplete: 40 of 125 training episodes"


def fake_cell(root: Path, task: str, agent: str, seed: int, successes: list[bool]) -> None:
    d = root / ("sevenbot" if task == "reach" else "px100") / task / agent / f"seed{seed}"
    d.mkdir(parents=True)
    p = Protocol(robot="px100", task=task, agent=agent, seed=seed, **PAPER_CELL)
    progress = Progress(p)
    for n, ok in enumerate(successes, 1):
        progress.on_result(result("train", ok, -3.0 if ok else -10.0, n))
    write_results(p, d, progress, None, {}, False, extra={"cpu": "CPU", "precision": "fp32"})


def test_the_table_has_a_row_per_cell_the_paper_beside_and_the_curves(tmp_path):
    rng = np.random.default_rng(0)
    for seed in range(4):
        fake_cell(tmp_path, "px100-block-picking", "myoe", seed, list(rng.random(125) < 0.8))
        fake_cell(tmp_path, "px100-block-picking", "laifo", seed, list(rng.random(125) < 0.3))
    fake_cell(tmp_path, "reach", "myoe", 0, [False] * 60)  # unfinished: left out
    assert real_arm_table.main([str(tmp_path)]) == 0
    with open(tmp_path / "summary.csv") as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 8 and tuple(rows[0]) == real_arm_table.COLUMNS
    myoe = [float(r["success_last20"]) for r in rows if r["agent"] == "myoe"]
    assert 0.5 < np.mean(myoe) < 1.0
    table = (tmp_path / "table.md").read_text()
    assert "0.89 ± 0.05 (reward 80.78 ± 4.48)" in table and "| LAIfO | 4 |" in table
    assert "Not in the table (1" in table
    if aggregate.rliable_available():  # the IQM and its interval, else the table says why
        iqm = aggregate.iqm_with_ci({"m": np.array([[v] for v in myoe])})["m"]
        assert iqm[1] <= iqm[0] <= iqm[2] and f"{iqm[0]:.2f} [" in table
    else:
        assert "rliable not installed" in table
    assert (tmp_path / "learning_curves.png").stat().st_size > 10_000


@pytest.mark.slow
def test_a_px100_cell_runs_through_the_driver_on_the_twins_bus(tmp_path):
    """Three training episodes at 1 Hz from two shaking demos (a few updates): the cell runs
    the driver, stops after its episode budget and reads its headline from those episodes."""
    p = Protocol(robot="px100", task="px100-block-picking", episodes=3, eval_interval=0,
                 last_n=20, episode_steps=10, demos=2, demo_shaking=0.15,
                 config_overrides=json.dumps({"runtime.pretrain_updates": 4}),
                 run_dir=str(tmp_path / "cell"))
    _, summary = evaluate.run(p)
    assert summary["failed_node"] is None and not summary["interrupted"]
    assert summary["train_episodes"] == 3 and summary["eval_episodes"] == 0
    assert summary["headline_mode"] == "train" and summary["last_n_episodes"] == 3
    assert summary["train_env_steps"] <= 30
    logs = "".join(f.read_text() for f in (tmp_path / "cell" / "logs").glob("*.log"))
    assert "px100_driver" in logs and "block at" in logs  # the driver, on the twin's bus


def test_agreement_is_fishers_exact_test_on_the_two_success_counts():
    from myoe_lab import policy_agreement

    fail = (False, -10.0, 10)
    same = policy_agreement.compare({"sim_bridge": [(True, -3.0, 4)] * 6 + [fail] * 4,
                                     "driver": [(True, -4.0, 5)] * 5 + [fail] * 5})
    assert same["agree"] and same["success"] == {"sim_bridge": 0.6, "driver": 0.5}
    assert same["return"]["sim_bridge"] == pytest.approx((6 * -3.0 + 4 * -10.0) / 10)
    apart = policy_agreement.compare({"sim_bridge": [(True, -3.0, 4)] * 10,
                                      "driver": [(False, -10.0, 10)] * 10})
    assert not apart["agree"] and apart["fisher_p"] < 0.001


class StillActing:
    """Acts with the middle of the action range (an ActorLoop's acting, no model)."""

    config_hash = "still"

    def __init__(self, spec):
        self.action = ((np.asarray(spec.action_low) + np.asarray(spec.action_high)) / 2
                       ).astype(np.float32)

    def initial_state(self, batch):
        return {}

    def act_drawn(self, batch, state, mode):
        n = len(batch["is_first"])
        return np.tile(self.action, (n, 1)), np.tile(self.action, (n, 1)), {}


def test_a_robot_node_over_ros_plays_the_actors_episodes(tmp_path):
    from myoe_agent.core.loops.actor_settings import ActorSettings
    from myoe_agent.core.loops.local_runner import LocalRunner
    from myoe_agent.tools.record_demos import ros_process, stop
    from myoe_lab.robot_over_ros import RobotOverRos

    namespace = "/over_ros_test"
    proc = ros_process("myoe_sim_bridge", "sim_bridge", namespace,
                       ["robot:=pointmass", "task:=reach", "seed:=0", "max_episode_steps:=7"])
    try:
        env = RobotOverRos(namespace, timeout_s=60.0)
        try:
            assert env.spec.robot == "pointmass" and env.spec.max_episode_steps == 7
            runner = LocalRunner(env, StillActing(env.spec),
                                 ActorSettings(mode="eval", wait_for_weights=False), seed=0)
            ends = [runner.episode() for _ in range(2)]
        finally:
            env.close()
    finally:
        stop(proc, "sim_bridge")
    for finished in ends:  # whole episodes of the bridge's length, every row through ROS
        assert finished.end.mode == "eval" and finished.end.length == 7
        assert len(finished.columns["reward"]) == 8 and finished.columns["is_first"][0]
    assert proc.returncode is not None
