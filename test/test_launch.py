"""The bringup graph description: defaults, checks, and the processes it plans."""

import pytest

from myoe_agent.tools import bringup, launch


def base_config(**extra):
    config = {"robot": {"parameters": {"robot": "pointmass", "task": "reach", "seed": 3}},
              "agent": {"preset": "tiny"}, "run_dir": "runs/t"}
    config.update(extra)
    return config


def test_plan_has_replay_learner_and_a_robot_and_actor_per_actor():
    graph = launch.Graph(base_config(num_actors=2))
    names = [n.name for n in graph.nodes]
    assert names == ["replay_server", "learner", "a0/robot", "a0/actor", "a1/robot", "a1/actor"]
    robot1 = next(n for n in graph.nodes if n.name == "a1/robot")
    assert robot1.argv[-2:] == ["-r", "__ns:=/a1"]
    params = open(robot1.argv[robot1.argv.index("--params-file") + 1]).read()
    assert "seed: 1003" in params  # each robot its own seed
    actor = open(graph.nodes[3].argv[3]).read()
    learner = open(graph.nodes[1].argv[3]).read()
    assert "preset: tiny" in actor and "preset: tiny" in learner


def test_num_envs_goes_to_each_robot_and_one_env_adds_nothing():
    def robot_params(graph):
        robot = next(n for n in graph.nodes if n.name == "a0/robot")
        return open(robot.argv[robot.argv.index("--params-file") + 1]).read()

    assert "num_envs: 4" in robot_params(launch.Graph(base_config(num_envs=4)))
    assert "num_envs" not in robot_params(launch.Graph(base_config()))  # a driver's params


@pytest.mark.parametrize("config, message", [
    ({"robot": {"parameters": {}}, "bogus": 1}, "unknown bringup keys"),
    ({}, "bringup needs robot"),
    ({"robot": {"parameters": {}}, "num_actors": 0}, "num_actors must be a positive"),
    ({"robot": {"parameters": {}}, "num_envs": 0}, "num_envs must be a positive"),
    ({"robot": {"package": "no_such_pkg", "executable": "x", "parameters": {}}},
     "package 'no_such_pkg' is not installed"),
])
def test_bad_descriptions_are_refused_with_a_reason(config, message):
    with pytest.raises(launch.GraphConfigError, match=message):
        launch.Graph(config)


def test_set_overrides_nested_keys():
    config = base_config()
    bringup.apply_set(config, "agent.preset=cpu")
    bringup.apply_set(config, "num_actors=3")
    assert config["agent"]["preset"] == "cpu" and config["num_actors"] == 3
    with pytest.raises(launch.GraphConfigError):
        bringup.apply_set(config, "novalue")
