"""bringup as a user runs it: separate processes, Ctrl-C saves every node's state, a restart
resumes, and a killed node makes bringup exit non-zero."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

from myoe_agent.tools.child_process import die_with_parent
from myoe_lab.expert_demos import prepare_demos

pytestmark = pytest.mark.slow


def write_config(tmp_path: Path, demos: Path) -> Path:
    config = {
        "run_dir": str(tmp_path / "run"), "num_actors": 1,
        # the train ratio: the replay server's samples_per_insert follows it
        "agent": {"preset": "tiny", "config_overrides": '{"runtime.train_ratio": 8.0}'},
        "robot": {"parameters": {"robot": "pointmass", "task": "reach", "seed": 0,
                                 "max_episode_steps": 40}},
        "replay_server": {"parameters": {"demo_paths": [str(demos)], "min_size_to_sample": 64}},
        "learner": {"parameters": {"publish_every": 5, "log_every_s": 1.0,
                                   "checkpoint_every_s": 2.0, "tensorboard": False}},
    }
    path = tmp_path / "bringup.yaml"
    path.write_text(yaml.safe_dump(config))
    return path


def start(config: Path, logs: Path) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "myoe_agent.tools.bringup", "--config",
                             str(config), "--log-dir", str(logs)], stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True,
                            preexec_fn=die_with_parent())  # a killed test session kills it


def wait_for(predicate, timeout: float, what: str, process: subprocess.Popen) -> None:
    end = time.monotonic() + timeout
    while not predicate():
        if process.poll() is not None:
            pytest.fail(f"bringup ended ({process.returncode}) while waiting for {what}:\n"
                        f"{process.stdout.read()}")
        if time.monotonic() > end:
            process.send_signal(signal.SIGINT)
            pytest.fail(f"timed out after {timeout:.0f} s waiting for {what}")
        time.sleep(0.5)


def checkpoint_step(run: Path) -> int:
    latest = run / "learner" / "checkpoints" / "latest"
    if not latest.exists():
        return -1
    return int(re.search(r"ckpt-(\d+)", latest.read_text()).group(1))


def test_ctrl_c_saves_a_restart_resumes_and_a_killed_node_fails_bringup(tmp_path):
    demos = prepare_demos("pointmass", "reach", tmp_path / "demos", count=5, seed=0,
                          max_episode_steps=40)
    config, run = write_config(tmp_path, demos), tmp_path / "run"
    logs = tmp_path / "logs"

    first = start(config, logs)
    wait_for(lambda: checkpoint_step(run) > 0, 180, "a periodic checkpoint", first)
    first.send_signal(signal.SIGINT)  # what Ctrl-C does
    out, _ = first.communicate(timeout=120)
    assert first.returncode == 0, out
    saved = checkpoint_step(run)
    assert saved > 0 and (run / "replay").is_dir()
    learner_log = (logs / "learner.log").read_text()
    assert f"checkpoint ckpt-{saved:09d}" in learner_log, "the learner saved on Ctrl-C"

    second = start(config, tmp_path / "logs2")
    wait_for(lambda: "resumed from" in _read(tmp_path / "logs2" / "learner.log"), 120,
             "the learner to resume", second)
    assert f"at update {saved}" in _read(tmp_path / "logs2" / "learner.log")
    pid = _learner_pid(second.pid)
    os.kill(pid, signal.SIGKILL)
    out, _ = second.communicate(timeout=120)
    assert second.returncode != 0
    assert "node learner exited with code" in out


def _read(path: Path) -> str:
    return path.read_text() if path.exists() else ""


def _learner_pid(bringup_pid: int) -> int:
    """The learner process among bringup's children."""
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text().split()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
        except OSError:
            continue
        if int(stat[3]) == bringup_pid and "/lib/myoe_agent/learner" in cmdline:
            return int(entry.name)
    raise AssertionError("no learner process under bringup")


def test_a_reset_that_cannot_complete_ends_bringup_with_the_drivers_reason(tmp_path):
    """The PX100 bringup on its emulated arm, whose reset cannot reach the reset pose in time:
    the actor tries twice (one retry), then it and bringup exit non-zero, and bringup's
    output names the joint and the distance. Within 120 s here (most of it start-up and the
    other nodes' clean stop); the reset's own share is 2 x reset_timeout_s + the retry delay."""
    src = Path(__file__).resolve().parents[1] / "src"
    config = yaml.safe_load((src / "myoe_px100_driver" / "config" /
                             "bringup_px100_block_picking.yaml").read_text())
    config["run_dir"] = str(tmp_path / "run")
    config["agent"]["preset"] = "tiny"
    config["robot"]["parameters"].update(emulate=True, reset_speed_rad_s=0.2,
                                         reset_timeout_s=1.0)
    config["actor"]["parameters"].update(wait_for_weights=False, reset_retries=1,
                                         reset_retry_delay_s=0.5)
    config["replay_server"]["parameters"]["demo_paths"] = []
    config["learner"]["parameters"]["tensorboard"] = False
    path = tmp_path / "bringup.yaml"
    path.write_text(yaml.safe_dump(config))
    process = start(path, tmp_path / "logs")
    try:
        out, _ = process.communicate(timeout=120)
    except subprocess.TimeoutExpired:
        process.send_signal(signal.SIGINT)
        out, _ = process.communicate(timeout=60)
        pytest.fail(f"bringup still ran after 120 s:\n{out}")
    assert process.returncode == 1, out
    assert "node a0/actor exited with code 1" in out
    assert "the robot's reset failed 2 times: moving to the reset pose: not reached within " \
        "1 s: shoulder is" in out
