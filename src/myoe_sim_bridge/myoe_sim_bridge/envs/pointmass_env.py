"""The 2-D point mass of `point_mass.py` (a SimEnv of its own) behind the bridge.

The module is imported only when a point mass is asked for. Its constructor receives the seed
and those of the bridge's options it declares that were set (unset ones keep the point mass's
own defaults); an option it does not take must be left unset, or the bridge says so.
"""

from __future__ import annotations

import dataclasses
import inspect
from typing import Any

import numpy as np

from myoe_sim_bridge.envs.options import EnvOptions

DEFAULT_TASKS = ("reach",)


def _module():
    try:
        from myoe_sim_bridge.envs import point_mass
    except ImportError as err:
        raise ValueError(f"robot 'pointmass' needs envs.point_mass: {err}") from None
    return point_mass


def pointmass_tasks() -> list[str]:
    return sorted(getattr(_module(), "TASKS", DEFAULT_TASKS))


def make_pointmass_env(task: str, options: EnvOptions) -> Any:
    """A PointMassEnv for `task`, given the options its constructor declares."""
    env_class = _module().PointMassEnv
    accepted = inspect.signature(env_class).parameters
    defaults = EnvOptions()
    kwargs: dict[str, Any] = {}
    if "task" in accepted:
        kwargs["task"] = task
    for field in dataclasses.fields(EnvOptions):
        value = getattr(options, field.name)
        changed = value != getattr(defaults, field.name)
        if field.name in accepted and (changed or field.name == "seed"):
            kwargs[field.name] = value  # unchanged options keep the point mass's defaults
        elif changed and field.name not in accepted and field.name != "action_noise":
            raise ValueError(f"the point mass does not take option {field.name!r} "
                             f"(it takes {sorted(accepted)})")
    return BridgedPointMass(env_class(**kwargs))


class BridgedPointMass:
    """The point mass as it is, plus the joint state the bridge publishes (x, y)."""

    def __init__(self, env: Any) -> None:
        self.env = env
        self.spec = env.spec

    def reset(self, seed: int | None = None):
        return self.env.reset(seed)

    def step(self, action: np.ndarray):
        return self.env.step(action)

    def close(self) -> None:
        self.env.close()

    def joint_state(self) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        return (tuple(self.spec.joint_names), np.array(self.env.pos, np.float64),
                np.array(self.env.vel, np.float64))


def make_pointmass_expert(task: str) -> Any:
    """The point mass module's own scripted expert."""
    module = _module()
    for name in ("PointMassExpert", "ScriptedExpert", "Expert"):
        if hasattr(module, name):
            expert_class = getattr(module, name)
            accepted = inspect.signature(expert_class).parameters
            return expert_class(task=task) if "task" in accepted else expert_class()
    raise ValueError("myoe_sim_bridge.envs.point_mass has no scripted expert class")
