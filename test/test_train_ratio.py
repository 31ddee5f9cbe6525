"""One train ratio (core/conf/train_ratio.py): the agent config's runtime.train_ratio sets the
in-process runner's updates per env step and, through the bringup, the graph's replay server's
samples_per_insert; a bringup that gives the replay server another ratio is refused before any
node starts, and a learner refuses (over DDS, before its first update) a replay server started
with another one."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import pytest
import yaml
from fake_log import Log
from rclpy.parameter import Parameter

from myoe_agent.core.conf.train_ratio import TrainRatioMismatch
from myoe_agent.core.loops import in_process as tl
from myoe_agent.core.loops.learner_loop import LearnerLoop, LearnerSettings
from myoe_agent.core.runtime.agent_choice import AgentChoice, make_agent
from myoe_agent.core.runtime.update_batches import service_sample
from myoe_agent.nodes.learner import LearnerNode
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_agent.tools import launch
from myoe_lab import evaluate
from myoe_sim_bridge.envs.registry import make_env

SPEC = make_env("pointmass", "reach").spec


def planned_replay_ratio(config: dict) -> float:
    """samples_per_insert in the parameter file the planned replay server node starts with."""
    graph = launch.Graph(config)
    node = next(n for n in graph.nodes if n.name == "replay_server")
    params_file = node.argv[node.argv.index("--params-file") + 1]
    return yaml.safe_load(Path(params_file).read_text())["/**"]["ros__parameters"][
        "samples_per_insert"]


def in_process_env_steps_per_update(protocol: evaluate.Protocol) -> float:
    agent = make_agent(AgentChoice(protocol.preset, protocol.agent, protocol.recipe,
                                   config_overrides=protocol.config_overrides), SPEC)
    with tempfile.TemporaryDirectory() as directory:
        learner = tl.in_process_learner(agent, tl.in_process_replay(SPEC, directory))
        return learner.env_steps_per_update


@pytest.mark.parametrize("overrides, ratio", [("{}", 32.0),
                                              ('{"runtime.train_ratio": 64.0}', 64.0)])
def test_one_setting_gives_both_runners_their_ratio(tmp_path, overrides, ratio):
    protocol = evaluate.Protocol(preset="tiny", env_steps=100, config_overrides=overrides)
    graph = evaluate.graph_config(protocol, tmp_path / "run", tmp_path / "demos")
    assert planned_replay_ratio(graph) == ratio
    rows_per_update = 8 * 16  # the tiny preset's batch x length
    assert in_process_env_steps_per_update(protocol) == rows_per_update / ratio


def bringup(replay_parameters: dict, overrides: str = "{}") -> dict:
    return {"agent": {"preset": "tiny", "config_overrides": overrides},
            "robot": {"parameters": {"robot": "pointmass", "task": "reach"}},
            "replay_server": {"parameters": replay_parameters}}


def test_a_bringup_that_gives_the_replay_another_ratio_is_refused():
    with pytest.raises(launch.GraphConfigError, match="replay_server.parameters: the replay "
                       "server's samples_per_insert is 8 but the agent's runtime.train_ratio "
                       "is 32"):
        launch.normalise(bringup({"samples_per_insert": 8.0}))
    agreeing = launch.normalise(bringup({"samples_per_insert": 8},
                                        json.dumps({"runtime.train_ratio": 8.0})))
    assert agreeing["replay_server"]["parameters"]["samples_per_insert"] == 8.0
    # 0 is no ratio at all (the benchmarks' replay), not another one
    off = launch.normalise(bringup({"samples_per_insert": 0.0}))
    assert off["replay_server"]["parameters"]["samples_per_insert"] == 0.0
    with pytest.raises(launch.GraphConfigError, match="agent: .*not valid JSON"):
        launch.normalise(bringup({}, "{runtime"))


def test_the_learner_loop_checks_the_replays_ratio_before_training():
    agent = make_agent(AgentChoice("tiny"), SPEC)
    with tempfile.TemporaryDirectory() as directory:
        replay = tl.in_process_replay(SPEC, directory)
        for stats, refused in (({"samples_per_insert": 8.0}, True),
                               ({"samples_per_insert": 32.0}, False),
                               ({"samples_per_insert": 0.0}, False)):
            log = Log()
            loop = LearnerLoop(agent, LearnerSettings(run_dir="", prefetch_depth=0),
                               service_sample(replay, agent.sequence_length), None, log,
                               replay_stats=lambda stats=stats: stats)
            if refused:
                with pytest.raises(TrainRatioMismatch, match="samples_per_insert is 8 but "
                                   "this learner's runtime.train_ratio is 32"):
                    loop.check_train_ratio()
            else:
                loop.check_train_ratio()
            assert log.said("warning", "no train ratio") == (stats["samples_per_insert"] == 0)


def test_a_learner_refuses_a_replay_server_of_another_ratio(ros_mt, tmp_path):
    spec_file = tmp_path / "spec.json"
    spec_file.write_text(json.dumps(SPEC.to_dict()))
    ros_mt.add(ReplayServerNode(context=ros_mt.context, parameter_overrides=[
        Parameter("directory", value=str(tmp_path / "replay")),
        Parameter("spec_file", value=str(spec_file)),
        Parameter("samples_per_insert", value=8.0)]))
    learner = ros_mt.add(LearnerNode(context=ros_mt.context, parameter_overrides=[
        Parameter("preset", value="tiny"), Parameter("spec_file", value=str(spec_file)),
        Parameter("run_dir", value=str(tmp_path / "learner")),
        Parameter("tensorboard", value=False)]))
    ros_mt.spin_until(lambda: learner.finished.done(), 60, "the learner to refuse")
    assert learner.finished.result() is False
    assert "refuses to train: the replay server's samples_per_insert is 8 but this " \
           "learner's runtime.train_ratio is 32" in learner.failed
    assert learner.agent.step == 0 and learner.counters["pretrain_updates"] == 0
    assert not (tmp_path / "learner" / "checkpoints").exists() or not any(
        (tmp_path / "learner" / "checkpoints").iterdir())
