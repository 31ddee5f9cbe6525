"""Which agent a process builds, and building it: the settings that pick the agent (preset,
algorithm, recipe, device, seed, config overrides, torch threads), shared by the actor and the
learner (one ROS parameter per field, params.declare_settings) and by the in-process runner; the
config they resolve to (core.conf.config.load_config); and the agent itself.
"""

from __future__ import annotations

import dataclasses
import json
from typing import TYPE_CHECKING, Any

from myoe_agent.core.conf.config import AgentConfig, load_config
from myoe_agent.core.conf.presets import AGENTS, DEFAULT_RECIPE
from myoe_robot_interface.settings import setting

if TYPE_CHECKING:
    from myoe_agent.core.runtime.agent import Agent
    from myoe_robot_interface.spec import RobotSpec


@dataclasses.dataclass(frozen=True)
class AgentChoice:
    """See the module docstring. The field names are the nodes' parameter names."""

    preset: str = setting("cpu", "agent size preset: tiny, cpu, pixels_cpu, paper_12m")
    agent: str = setting("myoe", "algorithm: " + ", ".join(AGENTS))
    recipe: str = setting(DEFAULT_RECIPE, "how the agent starts from its demos: selfimit "
                          "(bootstrap, and it also clones its own successful episodes), "
                          "bootstrap (pretraining, demos in every batch) or paper")
    device: str = setting("cpu", "torch device: cpu or cuda")
    agent_seed: int = setting(0, "seed of the agent's initialisation")
    config_overrides: str = setting("{}", "JSON object of config overrides, e.g. "
                                    "{\"runtime.train_ratio\": 64}")
    torch_threads: int = setting(1, "torch CPU threads (0: torch's default, one per core). 1 "
                                 "is fastest for these small models when other nodes share "
                                 "the cores: busy-waiting OpenMP threads starve the rest of "
                                 "the graph")

    def overrides(self) -> dict[str, Any]:
        """config_overrides as a dict; ValueError when it is not a JSON object."""
        try:
            overrides = json.loads(self.config_overrides or "{}")
        except json.JSONDecodeError as err:
            raise ValueError(f"config_overrides is not valid JSON: {err}") from None
        if not isinstance(overrides, dict):
            raise ValueError(f"config_overrides must be a JSON object, got "
                             f"{self.config_overrides!r}")
        return overrides

    def config(self) -> AgentConfig:
        """The agent's resolved config (preset, recipe, algorithm, overrides)."""
        return load_config(self.preset, agent=self.agent, overrides=self.overrides(),
                           recipe=self.recipe)

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> AgentChoice:
        """From a bringup's `agent:` section (its keys are these fields; others refused)."""
        unknown = set(values) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise ValueError(f"unknown agent setting(s) {sorted(unknown)}; the settings are "
                             f"{[f.name for f in dataclasses.fields(cls)]}")
        return cls(**values)


def make_agent(choice: AgentChoice, spec: RobotSpec) -> Agent:
    """Build the agent `choice` describes for this robot (imports torch only here)."""
    import torch

    from myoe_agent.core.runtime.agent import Agent

    if choice.torch_threads > 0:
        torch.set_num_threads(choice.torch_threads)
    return Agent(choice.config(), spec, device=choice.device, seed=choice.agent_seed)
