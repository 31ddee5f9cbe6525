"""What a run's figures depend on besides its protocol, for run.json: the CPU, the precision in
effect, the torch threads, how many learning runs shared the machine, and where the time went.

Runs on one machine register themselves under the system's temporary directory
(`myoe-running-cells/<pid>`), so a run counts the others whatever sweep or shell started them;
`peak` is the most seen at once during the run (sampled at its start and at every evaluation
round), this run included.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from pathlib import Path

CELLS_DIR = Path(tempfile.gettempdir()) / "myoe-running-cells"
PHASES = ("pretrain_s", "update_s", "env_s", "policy_s", "eval_s", "replay_s", "other_s")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process: alive
        return True
    return True


class RunningCells:
    """This process's entry among the learning runs on this machine (a context manager)."""

    def __init__(self, directory: Path = CELLS_DIR) -> None:
        self.directory = directory
        self.path = directory / str(os.getpid())
        self.peak = 0

    def __enter__(self) -> RunningCells:
        self.directory.mkdir(parents=True, exist_ok=True)
        self.path.write_text(str(os.getpid()))
        self.sample()
        return self

    def __exit__(self, *exc) -> None:
        self.path.unlink(missing_ok=True)

    def count(self) -> int:
        """Runs registered now whose process lives (entries of dead ones are removed)."""
        live = 0
        for entry in self.directory.glob("*"):
            if entry.name.isdigit() and _alive(int(entry.name)):
                live += 1
            else:
                entry.unlink(missing_ok=True)
        return live

    def sample(self) -> int:
        self.peak = max(self.peak, self.count())
        return self.peak


def machine_facts(precision: str, threads: int, concurrent_cells: int) -> dict:
    """run.json's `cpu`, `cpu_capability`, `precision` ("bf16" or "fp32"), `threads` (torch
    threads of the learning process) and `concurrent_cells`."""
    from myoe_agent.core.model.precision import cpu_capability, cpu_model
    return {"cpu": cpu_model(), "cpu_capability": cpu_capability(),
            "precision": "bf16" if precision == "bf16" else "fp32", "threads": int(threads),
            "concurrent_cells": int(concurrent_cells)}


def config_precision(preset: str, agent: str, recipe: str, overrides_json: str,
                     device: str) -> str:
    """The autocast the learner resolves for this config on this machine ("bf16"/"none")."""
    import json

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.model.precision import resolve_autocast
    config = load_config(preset, agent, json.loads(overrides_json or "{}"), recipe)
    return resolve_autocast(config.runtime.autocast, device)[0]


class PhaseClock:
    """Seconds spent per phase of a run (PHASES), each exclusive: time in a phase entered
    inside another (the replay's sampling inside an update) counts for the inner one only;
    `other_s` is the wall time no phase claimed."""

    def __init__(self, now: Callable[[], float] = time.perf_counter) -> None:
        self.now = now
        self.start = now()
        self.seconds = dict.fromkeys(PHASES, 0.0)
        self._open: list[str] = []

    @contextlib.contextmanager
    def phase(self, name: str) -> Iterator[None]:
        began = self.now()
        self._open.append(name)
        try:
            yield
        finally:
            self._open.pop()
            spent = self.now() - began
            self.seconds[name] += spent
            if self._open:
                self.seconds[self._open[-1]] -= spent

    def timed(self, name: str, fn: Callable, not_within: tuple[str, ...] = ()) -> Callable:
        """`fn` with its calls' time added to phase `name`, unless the phase open at the call
        is one of `not_within` (which then keeps the time)."""
        def wrapper(*args, **kwargs):
            if self._open and self._open[-1] in not_within:
                return fn(*args, **kwargs)
            with self.phase(name):
                return fn(*args, **kwargs)
        return wrapper

    def summary(self) -> dict[str, float]:
        out = {k: round(v, 2) for k, v in self.seconds.items() if k != "other_s"}
        wall = self.now() - self.start
        out["other_s"] = round(max(wall - sum(out.values()), 0.0), 2)
        return out


class TimedEnv:
    """An env whose reset and step calls count as phase `name` of `clock` (the simulator's
    share of the training env steps; the policy is timed apart), except inside an evaluation
    episode (eval_s keeps the whole episode)."""

    def __init__(self, env, clock: PhaseClock, name: str = "env_s") -> None:
        self._env, self.spec = env, env.spec
        self.reset = clock.timed(name, env.reset, not_within=("eval_s",))
        self.step = clock.timed(name, env.step, not_within=("eval_s",))

    def __getattr__(self, item):
        return getattr(self._env, item)


class TimedActing:
    """An agent whose act_drawn calls count as phase `name` of `clock` (the policy's share of
    the training env steps), except inside an evaluation episode."""

    def __init__(self, agent, clock: PhaseClock, name: str = "policy_s") -> None:
        self._agent = agent
        self.act_drawn = clock.timed(name, agent.act_drawn, not_within=("eval_s",))

    def __getattr__(self, item):
        return getattr(self._agent, item)
