"""The parameters that pick the agent (shared by actor and learner), and building that agent."""

from __future__ import annotations

import json
from typing import Any

from rclpy.node import Node

from myoe_agent.core.presets import AGENTS, DEFAULT_RECIPE
from myoe_robot_interface.params import declare
from myoe_robot_interface.spec import RobotSpec


def declare_agent_params(node: Node) -> dict[str, Any]:
    """The parameters that pick the agent: preset, algorithm, device, seed, overrides."""
    return {
        "preset": declare(node, "preset", "cpu", "agent size preset: tiny, cpu, pixels_cpu, "
                          "paper_12m"),
        "agent": declare(node, "agent", "myoe", "algorithm: " + ", ".join(AGENTS)),
        "recipe": declare(node, "recipe", DEFAULT_RECIPE, "how the agent starts from its "
                          "demos: selfimit (bootstrap, and it also clones its own successful "
                          "episodes), bootstrap (pretraining, demos in every batch) or paper"),
        "device": declare(node, "device", "cpu", "torch device: cpu or cuda"),
        "agent_seed": declare(node, "agent_seed", 0, "seed of the agent's initialisation"),
        "overrides": declare(node, "config_overrides", "{}", "JSON object of config "
                             "overrides, e.g. {\"batch_size\": 8}"),
        "torch_threads": declare(node, "torch_threads", 1, "torch CPU threads (0: torch's "
                                 "default, one per core). 1 is fastest for these small models "
                                 "when other nodes share the cores: busy-waiting OpenMP "
                                 "threads starve the rest of the graph"),
    }


def make_agent(agent_params: dict[str, Any], spec: RobotSpec):
    """Build the agent these parameters describe (imports torch only here)."""
    import torch

    from myoe_agent.core.agent import Agent
    from myoe_agent.core.config import load_config

    if agent_params["torch_threads"] > 0:
        torch.set_num_threads(agent_params["torch_threads"])
    try:
        overrides = json.loads(agent_params["overrides"] or "{}")
    except json.JSONDecodeError as err:
        raise ValueError(f"config_overrides is not valid JSON: {err}") from None
    config = load_config(agent_params["preset"], agent=agent_params["agent"],
                         overrides=overrides, recipe=agent_params["recipe"])
    return Agent(config, spec, device=agent_params["device"], seed=agent_params["agent_seed"])
