"""The executors the sim bridge and the actor may spin on (myoe_robot_interface/executors.py)
must neither hang the loop nor the shutdown: the two nodes as processes, as bringup starts them,
run a fixed number of episodes of a batched bridge (num_envs 2) to the end, and the bridge stops
on SIGINT within its grace period. rclpy's EventsExecutor failed exactly this before the spin
went in slices (myoe_robot_interface/spin.py): the actor never came up and a bridge spinning on
it ignored SIGTERM. Both executors are run."""

from __future__ import annotations

import time

import pytest

from myoe_agent.tools import launch
from myoe_robot_interface.executors import CHOICES, ENV

EPISODES = 4


@pytest.mark.slow
@pytest.mark.timeout(300)
@pytest.mark.parametrize("executor", CHOICES)
def test_bridge_and_actor_processes_finish_a_fixed_run_and_stop(tmp_path, monkeypatch, executor):
    monkeypatch.setenv(ENV, executor)  # the nodes inherit it
    graph = launch.Graph({
        "num_actors": 1, "num_envs": 2, "agent": {"preset": "tiny"},
        "robot": {"parameters": {"robot": "pointmass", "task": "reach", "seed": 0,
                                 "max_episode_steps": 20}},
        "actor": {"parameters": {"mode": "eval", "wait_for_weights": False,
                                 "max_episodes": EPISODES}}}, log_dir=tmp_path)
    graph.nodes = [n for n in graph.nodes if "/" in n.name]  # a0/robot, a0/actor
    graph.start()
    try:
        deadline = time.monotonic() + 180.0
        while not graph.all_expected_done():
            dead = graph.poll_failure()
            assert dead is None, f"{dead.name} died:\n{dead.log_tail()}"
            assert time.monotonic() < deadline, \
                f"the run of {EPISODES} episodes did not finish:\n" + "\n".join(
                    f"{n.name}: {n.log_tail()}" for n in graph.nodes)
            time.sleep(0.5)
    finally:
        start = time.monotonic()
        codes = graph.stop(grace_s=15.0)
        stopped_s = time.monotonic() - start
    assert codes == {"a0/robot": 0, "a0/actor": 0}, codes
    assert stopped_s < 15.0, f"the bridge took {stopped_s:.1f} s to stop on SIGINT"
    log = (tmp_path / "a0_robot.log").read_text()
    assert log.count("steps, return") >= EPISODES
