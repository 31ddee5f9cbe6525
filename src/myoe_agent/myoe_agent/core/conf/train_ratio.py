"""One train ratio for both runners.

The train ratio (replayed steps per environment step, 32 in the reference) has one source: the
agent config's `runtime.train_ratio`. The in-process runner pays its updates with it
(LearnerLoop.owe: batch x length / ratio env steps per update); in the graph the replay
server's rate limiter enforces it as `samples_per_insert` (same unit), which the bringup sets
from the agent config. A replay server started by hand can still be given another value, so a
learner checks the replay's value before it trains and refuses a different one
(TrainRatioMismatch). A replay server with samples_per_insert 0 has no ratio at all (the
benchmarks' setting: the learner trains as fast as batches come); that is allowed and said.
"""

from __future__ import annotations

import math

HOW_TO_SET = ("set the ratio once, as runtime.train_ratio in the agent's config_overrides: the "
              "bringup (and evaluate) give it to the replay server as samples_per_insert")


class TrainRatioMismatch(ValueError):
    """The replay server limits sampling to another ratio than the learner's config."""


def replay_ratio_problem(config_ratio: float, replay_ratio: float,
                         whose: str = "this learner's") -> str | None:
    """Why `whose` config of `config_ratio` must not train against a replay server whose
    samples_per_insert is `replay_ratio`; None when they agree or the replay has no ratio (0)."""
    if replay_ratio == 0 or math.isclose(config_ratio, replay_ratio, rel_tol=1e-9):
        return None
    return (f"the replay server's samples_per_insert is {replay_ratio:g} but {whose} "
            f"runtime.train_ratio is {config_ratio:g}: the graph would train at one ratio and "
            f"the in-process runner at another; {HOW_TO_SET}")


def graph_replay_ratio(config_ratio: float, given: float | None) -> float:
    """The replay server's samples_per_insert for a graph of `config_ratio`: the config's, or
    `given` when it agrees or is 0 (no ratio); TrainRatioMismatch when it differs."""
    if given is None:
        return float(config_ratio)
    problem = replay_ratio_problem(config_ratio, float(given), whose="the agent's")
    if problem is not None:
        raise TrainRatioMismatch(problem)
    return float(given)
