"""The point mass (myoe_sim_bridge.envs.point_mass) through the bridge: registry, options, joint
state, and its expert driving it over DDS through the scripted_expert node."""

import numpy as np
import pytest
from rclpy.parameter import Parameter

from myoe_sim_bridge.envs.registry import make_env, valid_tasks
from myoe_sim_bridge.expert_node import ExpertNode
from myoe_sim_bridge.sim_bridge_node import SimBridgeNode


def test_pointmass_is_offered_with_the_bridge_options():
    assert valid_tasks("pointmass") == ["reach"]
    env = make_env("pointmass", "reach", seed=2, max_episode_steps=7, cameras=("top",))
    try:
        obs = env.reset()
        assert env.spec.max_episode_steps == 7 and env.spec.camera_names == ("top",)
        assert obs["images"]["top"].shape == (64, 64, 3) and obs["goal"].shape == (2,)
        names, position, velocity = env.joint_state()
        assert names == ("x", "y")
        np.testing.assert_allclose(position, obs["state"][:2], atol=1e-6)
        for _ in range(7):
            obs = env.step(np.zeros(2))
        assert obs["is_last"]
    finally:
        env.close()
    with pytest.raises(ValueError, match="unknown option.*'goal_observable'"):
        make_env("pointmass", "reach", goal_observable=True)


def test_pointmass_expert_over_dds(ros):
    ros.add(SimBridgeNode(context=ros.context, parameter_overrides=[
        Parameter("robot", value="pointmass"), Parameter("task", value="reach")]))
    expert = ros.add(ExpertNode(context=ros.context, parameter_overrides=[
        Parameter("episodes", value=3), Parameter("noise_std", value=0.1)]))
    ros.spin_until(expert.finished.done, 30, "three point mass episodes")
    assert not expert.error and [ok for ok, _ in expert.results] == [True] * 3
