"""A sweep's grid: tasks (with their demo noise) x agents x seeds and the protocol settings they
share, from the sweep YAML (see myoe_lab.sweep's docstring) or the command line; each cell's
protocol and run directory; a task's row label."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Any

from myoe_lab.protocol import Protocol

PER_CELL = ("task", "agent", "seed", "demo_noise", "run_dir")  # set by the grid, not protocol
DEFAULT_PROTOCOL = {"env_steps": 15_000, "minutes": 5.0, "last_n": 20}  # CPU-sized
GRID_KEYS = ("name", "tasks", "agents", "seeds", "protocol")


def task_label(task: str, demo_noise: float) -> str:
    """The name a task's row goes by: `reach-v3`, or `reach-v3+noise0.3` for noisy demos."""
    return task if demo_noise == 0 else f"{task}+noise{demo_noise:g}"


def task_from_label(text: str, demo_noise: float | None = None) -> dict[str, Any]:
    """A --tasks entry as a grid task: a task name, or a row's label as task_label writes it
    (`reach-v3+noise0.3`, as the dry run and the report show rows), whose noise must then agree
    with --demo-noise when that is given too."""
    task, sep, noise_text = text.rpartition("+noise")
    if not sep:
        return {"task": text, "demo_noise": demo_noise or 0.0}
    try:
        noise = float(noise_text)
    except ValueError:
        raise ValueError(f"task {text!r}: the row label's noise {noise_text!r} is not a "
                         "number (a row is `task` or `task+noise<std>`)") from None
    if demo_noise is not None and demo_noise != noise:
        raise ValueError(f"task {text!r} says demo noise {noise:g}, --demo-noise says "
                         f"{demo_noise:g}")
    return {"task": task, "demo_noise": noise}


@dataclasses.dataclass(frozen=True)
class Cell:
    """One run of the grid."""

    task: str
    demo_noise: float
    agent: str
    seed: int

    @property
    def label(self) -> str:
        return task_label(self.task, self.demo_noise)

    def run_dir(self, root: Path) -> Path:
        return root / self.label / self.agent / f"seed{self.seed}"


@dataclasses.dataclass
class Grid:
    """Tasks (with their demo noise) x agents x seeds, and the protocol settings they share."""

    name: str
    tasks: list[tuple[str, float]]
    agents: list[str]
    seeds: list[int]
    protocol: dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        for key in ("tasks", "agents", "seeds"):
            if not getattr(self, key):
                raise ValueError(f"the sweep grid has no {key}")
        if not self.name or "/" in self.name:
            raise ValueError(f"sweep name must be a plain non-empty name, got {self.name!r}")
        valid = {f.name for f in dataclasses.fields(Protocol)} - set(PER_CELL)
        for key in self.protocol:
            if key in PER_CELL:
                raise ValueError(f"protocol key {key!r} is set per cell by the grid; give it "
                                 f"under tasks/agents/seeds instead")
            if key not in valid:
                raise ValueError(f"unknown protocol key {key!r}; valid: {sorted(valid)}")
        self.protocol_for(self.cells()[0], Path("."))  # budget and types checked once here

    def cells(self) -> list[Cell]:
        return [Cell(task, noise, agent, seed) for task, noise in self.tasks
                for agent in self.agents for seed in self.seeds]

    def protocol_for(self, cell: Cell, root: Path) -> Protocol:
        defaults = Protocol(env_steps=1)
        values = {}
        for key, value in self.protocol.items():
            if key == "config_overrides" and isinstance(value, dict):
                value = json.dumps(value, sort_keys=True)  # the JSON the graph's nodes read
            kind = type(getattr(defaults, key))
            try:
                values[key] = tuple(value) if kind is tuple else kind(value)
            except (TypeError, ValueError):
                raise ValueError(f"protocol key {key!r} must be of type {kind.__name__}, got "
                                 f"{value!r}") from None
        return Protocol(**values, task=cell.task, agent=cell.agent, seed=cell.seed,
                        demo_noise=cell.demo_noise, run_dir=str(cell.run_dir(root)))


def parse_tasks(items: list[Any], default_noise: float = 0.0) -> list[tuple[str, float]]:
    """Grid tasks: names, or {task: name, demo_noise: std} entries."""
    out = []
    for item in items:
        if isinstance(item, str):
            out.append((item, float(default_noise)))
        elif isinstance(item, dict) and "task" in item and set(item) <= {"task", "demo_noise"}:
            out.append((str(item["task"]), float(item.get("demo_noise", default_noise))))
        else:
            raise ValueError(f"a task is a name or {{task: name, demo_noise: std}}; got {item!r}")
    for task, noise in out:
        if not math.isfinite(noise) or noise < 0:
            raise ValueError(f"demo_noise of {task} must be >= 0, got {noise}")
    if len(set(out)) != len(out):
        raise ValueError(f"a task is listed twice in {out}")
    return out


def grid_from_dict(data: dict[str, Any]) -> Grid:
    """A Grid from the YAML's mapping (see the module docstring)."""
    if not isinstance(data, dict):
        raise ValueError("a sweep YAML is a mapping with keys " + ", ".join(GRID_KEYS))
    unknown = sorted(set(data) - set(GRID_KEYS))
    if unknown:
        raise ValueError(f"unknown sweep key(s) {unknown}; valid: {list(GRID_KEYS)}")
    protocol = dict(DEFAULT_PROTOCOL, **(data.get("protocol") or {}))
    return Grid(name=str(data.get("name", "")), tasks=parse_tasks(data.get("tasks") or []),
                agents=[str(a) for a in data.get("agents") or []],
                seeds=[int(s) for s in data.get("seeds") or []], protocol=protocol)


def resolve_config(name: str) -> Path:
    """A path, or the name of a YAML in myoe_lab's share/config."""
    path = Path(name)
    if path.is_file():
        return path
    from ament_index_python.packages import get_package_share_directory

    shared = Path(get_package_share_directory("myoe_lab")) / "config" / name
    for candidate in (shared, shared.with_suffix(".yaml")):
        if candidate.is_file():
            return candidate
    raise ValueError(f"no config {name!r} (a path, or a file in {shared.parent})")


def grid_to_dict(grid: Grid) -> dict[str, Any]:
    return {"name": grid.name, "agents": grid.agents, "seeds": grid.seeds,
            "protocol": grid.protocol,
            "tasks": [t if n == 0 else {"task": t, "demo_noise": n} for t, n in grid.tasks]}
