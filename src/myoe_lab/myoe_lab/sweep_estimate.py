"""A sweep cell's expected wall time: the cell-time model (myoe_lab.cell_time) of the sweep's
finished in-process cells of the same agent and config, else the older estimate at a rate of
training env steps per second (measured per agent on the sweep's finished runs, else assumed)."""

from __future__ import annotations

import json
from pathlib import Path

from myoe_lab import cell_time, real_arm
from myoe_lab.protocol import DRIVEN_ROBOTS, Protocol

STARTUP_S = 40.0   # demos and graph start, inside a cell's minutes budget (measured: 30-50 s)
STOP_S = 10.0      # stopping the graph, writing results (after the budget)
DEFAULT_STEPS_PER_S = 40.0  # training env steps/s through the graph, cpu preset (measured:
                            # 45 on 2 shared cores, drawer-close-v3, 150-step episodes)


def estimate_s(protocol: Protocol, steps_per_s: float) -> float:
    """Expected wall time of one cell: start-up and training until the budget that ends it
    first (the minutes budget counts from the start), then the stop."""
    limits = []
    if protocol.minutes > 0:
        limits.append(protocol.minutes * 60)
    if protocol.env_steps > 0:
        limits.append(STARTUP_S + protocol.env_steps / max(steps_per_s, 1e-6))
    if protocol.episodes > 0:  # a driven arm's at its control rate, resets included
        per_episode = (real_arm.EPISODE_WALL_S if protocol.robot in DRIVEN_ROBOTS
                       else protocol.episode_steps / max(steps_per_s, 1e-6))
        limits.append(STARTUP_S + protocol.episodes * per_episode)
    return min(limits) + STOP_S


def estimate(protocol: Protocol, models: dict, steps_per_s: float) -> tuple[float, str]:
    """A cell's expected wall time: the cell-time model's from this sweep's finished in-process
    cells of the same agent and config, else at `steps_per_s`; and which of the two it is."""
    model = cell_time.predict_cell(protocol, models)
    if model is not None:
        return model + STOP_S, " (cell-time model)"
    return estimate_s(protocol, steps_per_s), ""


def measured_rates(root: Path) -> dict[str, float]:
    """Training env steps per second per agent, over the complete runs under `root`."""
    steps: dict[str, float] = {}
    seconds: dict[str, float] = {}
    for path in root.rglob("run.json"):
        try:
            summary = json.loads(path.read_text())
            agent = summary["protocol"]["agent"]
        except (OSError, json.JSONDecodeError, KeyError, TypeError):
            continue
        if summary.get("failed_node") or summary.get("interrupted"):
            continue
        steps[agent] = steps.get(agent, 0.0) + summary.get("train_env_steps", 0)
        seconds[agent] = seconds.get(agent, 0.0) + max(summary.get("wall_s", 0) - STARTUP_S, 0)
    return {a: steps[a] / seconds[a] for a in steps if steps[a] > 0 and seconds[a] > 0}
