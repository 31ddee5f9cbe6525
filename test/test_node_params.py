"""One source for every node setting: each shipped parameter file (config/<node>.yaml) lists
exactly the parameters its node declares, with the node's defaults (which come from the core
settings dataclasses), and a bounded parameter is declared with its range and refused outside
it, with a message that names it."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from rclpy.parameter import Parameter

from myoe_agent.nodes.actor import ActorNode
from myoe_agent.nodes.learner import LearnerNode
from myoe_agent.nodes.replay_server import ReplayServerNode

CONFIG = Path(__file__).resolve().parents[1] / "src" / "myoe_agent" / "config"
ROS_OWN = {"use_sim_time", "start_type_description_service"}  # rclpy declares these itself


@pytest.mark.parametrize("node_class, file", [(ActorNode, "actor.yaml"),
                                              (LearnerNode, "learner.yaml"),
                                              (ReplayServerNode, "replay_server.yaml")])
def test_the_shipped_parameter_file_is_the_nodes_declared_defaults(ros, node_class, file):
    node = ros.add(node_class(context=ros.context))
    declared = {name: p.value for name, p in node._parameters.items()
                if name not in ROS_OWN}
    shipped = yaml.safe_load((CONFIG / file).read_text())["/**"]["ros__parameters"]
    assert sorted(shipped) == sorted(declared)
    differ = {k: (shipped[k], declared[k]) for k in shipped
              if shipped[k] != declared[k] and not (shipped[k] == [] and declared[k] is None)}
    assert differ == {}


def test_a_bounded_parameter_has_its_range_and_is_refused_outside_it(ros):
    node = ros.add(ReplayServerNode(context=ros.context))
    discount = node.describe_parameter("label_discount").floating_point_range[0]
    assert (discount.from_value, discount.to_value) == (0.0, 1.0)
    assert node.describe_parameter("capacity").integer_range[0].from_value == 1
    for name, value in (("label_discount", 1.5), ("capacity", 0), ("error_buffer", -1)):
        with pytest.raises(ValueError, match=f"parameter '{name}' must be in"):
            ReplayServerNode(context=ros.context, parameter_overrides=[Parameter(name,
                                                                                 value=value)])
    with pytest.raises(ValueError, match="on_corrupt must be quarantine or fail"):
        ReplayServerNode(context=ros.context,
                         parameter_overrides=[Parameter("on_corrupt", value="ignore")])


def test_the_bridge_and_the_drivers_declare_their_settings_with_ranges(ros):
    """The sim bridge (its settings and EnvOptions) and a driver (the shared hardware settings,
    its episode machine's and its own) declare through the same idiom: ranges, arrays, checks."""
    from myoe_7bot_driver.sevenbot_node import SevenBotNode
    from myoe_sim_bridge.sim_bridge_node import SimBridgeNode

    bridge = ros.add(SimBridgeNode(context=ros.context, parameter_overrides=[
        Parameter("robot", value="pointmass"), Parameter("task", value="reach"),
        Parameter("cameras", value=[""])]))
    assert bridge.describe_parameter("num_envs").integer_range[0].from_value == 1
    assert bridge.describe_parameter("action_repeat").integer_range[0].from_value == 1
    assert bridge.frame_id == "pointmass" and bridge.spec.camera_names == ()
    refused = [("num_envs", 0, "must be in"), ("image_size", 0, "must be in"),
               ("reward", "shaped", "reward must be one of")]
    for name, value, says in refused:
        with pytest.raises(ValueError, match=says):
            SimBridgeNode(context=ros.context, parameter_overrides=[
                Parameter("robot", value="pointmass"), Parameter("task", value="reach"),
                Parameter(name, value=value)])
    refused = [("speed_scale", 1.5, "parameter 'speed_scale' must be in"),
               ("max_episode_steps", 0, "parameter 'max_episode_steps' must be in"),
               ("shutdown_mode", "off", "shutdown_mode must be one of"),
               ("watchdog_timeout_s", 0.05, "must be longer than one control period"),
               ("feedback_rate_hz", 60, "parameter 'feedback_rate_hz' must be in")]
    for name, value, says in refused:  # all refused before any port is opened
        with pytest.raises(ValueError, match=says):
            SevenBotNode(context=ros.context, parameter_overrides=[Parameter(name, value=value)])
