"""Sweeps: the evaluation protocol over a grid of tasks x agents x seeds, resumable.

  ./myoe run myoe_lab sweep --config sweep_metaworld.yaml [--dry-run]
  ./myoe run myoe_lab sweep --name quick --tasks reach-v3 --agents myoe mbc --seeds 0 1 \
      --env-steps 5000 --minutes 3 [--demo-noise 0.3]

Every cell (task, demo noise, agent, seed) runs `evaluate` in its own process (a crashed run
does not end the sweep) into runs/sweeps/<name>/<task>/<agent>/seed<k>/, where <task> carries a
`+noise<std>` suffix for imperfect demonstrations. A cell whose run.json is complete (not
interrupted, no failed node) is skipped, so calling the same sweep again resumes it; a cell
that ended badly is run again from scratch. Sweeps may share a root (one per core, say with
disjoint --agents): a cell another sweep is running is skipped (myoe_lab/cell_lock.py). An
in-process grid runs one cell per core side by side by default (`--jobs`, sweep_jobs.py), each
with a ROS domain of its own; a graph grid one at a time. One progress bar over the cells, and
the cell-time model's estimate when the sweep starts, give the ETA;
`--dry-run` lists the cells and the time they are estimated to take. `--ray [ADDRESS]` runs an
in-process grid's cells as tasks of a Ray cluster, or of a local Ray of the sweep's own, each
cell's files written here as always (sweep_ray.py; Ray is an optional extra). The sweep holds a
ROS_DOMAIN_ID of its own, so its graphs never meet another one on this machine (it refuses to
start if nodes are already running there, naming them), and gives its nodes one torch thread
each unless told otherwise (--torch-threads). The runs, and their nodes, die with the sweep.

A grid YAML (a path or a file in myoe_lab's config/); `config_overrides` may be a mapping, and
a `base:` key names the grid a variant changes (myoe_lab/grid_yaml.py):

  name: metaworld
  agents: [myoe, dreamer_bc, mbc, ppo_bc]
  seeds: [0, 1]
  protocol: {robot: metaworld, preset: cpu, env_steps: 15000, minutes: 5, last_n: 20,
             config_overrides: {runtime.pretrain_updates: 1200}}
  tasks:
    - drawer-close-v3
    - {task: reach-v3, demo_noise: 0.3}
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import yaml

from myoe_agent.core.conf.presets import DEFAULT_RECIPE
from myoe_agent.core.runtime.metrics_log import format_duration
from myoe_agent.tools import launch
from myoe_agent.tools.child_process import die_with_parent
from myoe_lab import cell_time
from myoe_lab.cell_lock import CellLock
from myoe_lab.grid_yaml import load_grid_yaml
from myoe_lab.protocol import Protocol
from myoe_lab.sweep_estimate import (
    DEFAULT_STEPS_PER_S,
    STARTUP_S,
    STOP_S,
    estimate,
    measured_rates,
)
from myoe_lab.sweep_grid import (
    Cell,
    Grid,
    grid_from_dict,
    grid_to_dict,
    parse_tasks,
    resolve_config,
    task_from_label,
)
from myoe_lab.sweep_jobs import side_by_side
from myoe_robot_interface.ros_domain import claim_domain_id

LOCKS = ".locks"  # <root>/.locks/<cell>.lock: held by the sweep running the cell (cell_lock.py)


def cell_state(protocol: Protocol) -> str:
    """"done" when run.json holds a complete run of this protocol; else why it must run:
    "missing" (no directory), "incomplete: ..." (a crashed, interrupted or failed run, whose
    directory is removed before the cell runs again). A finished run of another protocol is an
    error."""
    path = Path(protocol.run_dir) / "run.json"
    if not path.exists():
        return "incomplete: no run.json" if path.parent.exists() else "missing"
    try:
        summary = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        return f"incomplete: unreadable run.json ({err})"
    if summary.get("interrupted"):
        return "incomplete: interrupted"
    if summary.get("failed_node"):
        return f"incomplete: node {summary['failed_node']} died"
    if protocol.episodes and summary.get("train_episodes", 0) < protocol.episodes \
            and not protocol.minutes:  # ended before its episode budget, for whatever reason
        return (f"incomplete: {summary.get('train_episodes', 0)} of {protocol.episodes} "
                "training episodes")
    stored = summary.get("protocol", {})
    wanted = json.loads(json.dumps(dataclasses.asdict(protocol)))
    default = json.loads(json.dumps(dataclasses.asdict(Protocol(env_steps=1))))
    # a key a run.json predates holds its default (e.g. runner: graph before there was a choice)
    differ = sorted(k for k in wanted
                    if k != "run_dir" and stored.get(k, default[k]) != wanted[k])
    if differ:
        raise ValueError(f"{path} holds a finished run with other settings ({', '.join(differ)}"
                         "); give the sweep another --name or remove that directory")
    return "done"


def evaluate_argv(protocol: Protocol) -> list[str]:
    """The `evaluate` command line of a protocol."""
    argv = [sys.executable, "-m", "myoe_lab.evaluate"]
    for f in dataclasses.fields(Protocol):
        value = getattr(protocol, f.name)
        flag = "--" + f.name.replace("_", "-")
        argv += [flag, *value] if isinstance(value, tuple) else [flag, str(value)]
    return argv


RUNNING: set = set()  # the cells' evaluate processes (Popen) or Ray tasks now (sweep_jobs)


def run_subprocess(protocol: Protocol, on_line: Callable[[str], None],
                   argv: list[str] | None = None, domain: int | None = None) -> int:
    """Run one cell's `evaluate` (or `argv`) in a child process; its output goes to
    <run_dir>/evaluate.log, line by line as it comes, and to `on_line`. Returns the exit code.
    SIGTERM to the sweep is passed on to the child, which stops and writes what it has
    (run.json marked interrupted, results.csv), and then ends the sweep as Ctrl-C does
    (KeyboardInterrupt); without this the child died with the sweep (die_with_parent)
    before writing anything."""
    run_dir = Path(protocol.run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1")
    if domain is not None:  # a side-by-side cell's own (its graph must not hear the others)
        env.update(ROS_DOMAIN_ID=str(domain), MYOE_DOMAIN_CLAIMED=str(domain))
    with open(run_dir / "evaluate.log", "a", buffering=1) as log:
        # evaluate (and through it its graph) dies with the sweep, however the sweep ends.
        # Started from the thread that waits for it (run_sweep's, the main thread).
        proc = subprocess.Popen(argv or evaluate_argv(protocol), stdout=subprocess.PIPE,
                                stderr=subprocess.STDOUT, text=True, env=env,
                                preexec_fn=die_with_parent())
        RUNNING.add(proc)
        terminated = []

        def pass_on(signum, _frame) -> None:
            terminated.append(signum)
            proc.send_signal(signal.SIGTERM)

        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGTERM, pass_on) if main else None
        try:
            for line in proc.stdout:
                log.write(line)
                on_line(line.rstrip("\n"))
            code = proc.wait()
        except KeyboardInterrupt:  # the child got the SIGINT too: let it stop its graph
            proc.wait()
            raise
        finally:
            RUNNING.discard(proc)
            if main:
                signal.signal(signal.SIGTERM, previous)
    if terminated:
        raise KeyboardInterrupt
    return code


def plan(grid: Grid, root: Path) -> list[tuple[Cell, Protocol, str]]:
    """Every cell with its protocol and state."""
    out = []
    for cell in grid.cells():
        protocol = grid.protocol_for(cell, root)
        out.append((cell, protocol, cell_state(protocol)))
    return out


def describe(grid: Grid, root: Path, planned: list[tuple[Cell, Protocol, str]],
             default_rate: float, rates: dict[str, float] | None = None,
             known_agents: set[str] | None = None) -> str:
    """The dry run's listing: one line per cell and the estimated total, at each agent's
    measured rate (`rates`, train env steps/s) or else `default_rate`."""
    rates = rates or {}
    models = cell_time.finished_runs(root)
    lines = [f"sweep {grid.name}: {len(planned)} cells ({len(grid.tasks)} tasks x "
             f"{len(grid.agents)} agents x {len(grid.seeds)} seeds) in {root}"]
    todo, modelled = 0.0, 0
    for cell, protocol, state in planned:
        note = ""
        if known_agents is not None and cell.agent not in known_agents:
            note = "  (agent not in core.conf.config.AGENTS yet: this run will fail)"
        est, how = (0.0, "") if state == "done" else estimate(
            protocol, models, rates.get(cell.agent, default_rate))
        todo += est
        modelled += bool(how)
        lines.append(f"  {cell.label:<32} {cell.agent:<11} seed {cell.seed}  {state:<12} "
                     f"~{format_duration(est)}{how}{note}")
    used = ", ".join(f"{a} {rates.get(a, default_rate):.0f}" for a in grid.agents)
    lines.append(f"to run: {sum(s != 'done' for *_, s in planned)} cells, estimated "
                 f"{format_duration(todo)}, {modelled} of them by the cell-time model, the "
                 f"others at train env steps/s {used} ("
                 f"{'measured' if rates else 'assumed'}; default {default_rate:.0f}), "
                 f"{STARTUP_S + STOP_S:.0f} s start and stop per cell")
    return "\n".join(lines)


def result_line(cell: Cell, protocol: Protocol, code: int) -> str:
    path = Path(protocol.run_dir) / "run.json"
    if not path.exists():
        return f"[sweep] {cell.label} {cell.agent} seed {cell.seed}: no run.json (exit {code})"
    s = json.loads(path.read_text())
    status = "ok" if not s.get("failed_node") and not s.get("interrupted") else \
        f"FAILED ({s.get('failed_node') or 'interrupted'})"
    return (f"[sweep] {cell.label} {cell.agent} seed {cell.seed}: success over the last "
            f"{s['last_n_episodes']} eval episodes {s['success_last_n']:.2f}, "
            f"{s['train_env_steps']} train env steps, {format_duration(s['wall_s'])}, {status}")


def run_sweep(grid: Grid, root: Path,
              runner: Callable[..., int] = run_subprocess, jobs: int = 1) -> dict[str, int]:
    """Run every cell not done yet, `jobs` at once (sweep_jobs: each with a ROS domain of its
    own); returns counts of done, ran, failed cells."""
    from tqdm import tqdm

    root.mkdir(parents=True, exist_ok=True)
    (root / "sweep.yaml").write_text(yaml.safe_dump(grid_to_dict(grid), sort_keys=False))
    planned = plan(grid, root)
    done = sum(state == "done" for *_, state in planned)
    models, rates = cell_time.finished_runs(root), measured_rates(root)
    left = [estimate(p, models, rates.get(c.agent, DEFAULT_STEPS_PER_S))
            for c, p, state in planned if state != "done"]
    if left:
        modelled = sum(bool(how) for _, how in left)
        print(f"[sweep] {len(left)} cells to run, {jobs} at once: "
              f"~{format_duration(sum(s for s, _ in left) / min(jobs, len(left)))} ({modelled} "
              "by the cell-time model of this sweep's finished cells, the rest at train env "
              "steps/s)", flush=True)
    counts = {"done": done, "ran": 0, "failed": 0, "busy": 0}
    bar = tqdm(total=len(planned), initial=done, desc=f"sweep {grid.name}", unit="run",
               file=sys.stdout, dynamic_ncols=True)
    todo = [(cell, protocol) for cell, protocol, state in planned if state != "done"]
    lock = threading.Lock()  # counts and the bar, from the side-by-side threads

    def one(cell: Cell, protocol: Protocol, **run_options) -> None:
        with CellLock(root / LOCKS / f"{cell.label}-{cell.agent}-seed{cell.seed}.lock") as held:
            if not held:  # another sweep on this root is running it
                with lock:
                    bar.write(f"[sweep] {cell.label} {cell.agent} seed {cell.seed}: running in "
                              "another sweep; skipped")
                    counts["busy"] += 1
                    bar.update(1)
                return
            state = cell_state(protocol)  # again: another sweep may have finished it since
            if state == "done":
                return
            if state != "missing":  # an interrupted or failed run starts again from scratch
                bar.write(f"[sweep] {cell.label} {cell.agent} seed {cell.seed}: {state}; "
                          "running it again")
                shutil.rmtree(protocol.run_dir)
            bar.set_postfix_str(f"{cell.label} {cell.agent} seed {cell.seed}")

            def on_line(line: str) -> None:
                if line.startswith("[eval] round"):
                    bar.set_postfix_str(f"{cell.label} {cell.agent} s{cell.seed} | " +
                                        line.split("|")[1].strip())

            code = runner(protocol, on_line, **run_options)
            with lock:
                counts["ran"] += 1
                counts["failed"] += cell_state(protocol) != "done"
                bar.write(result_line(cell, protocol, code))
                bar.update(1)

    if jobs > 1 and len(todo) > 1:
        side_by_side(todo, one, jobs, RUNNING)
    else:
        for cell, protocol in todo:
            one(cell, protocol)
    bar.close()
    return counts


def grid_from_args(args: argparse.Namespace) -> Grid:
    """The YAML's grid (if any) with the command line's settings on top."""
    data: dict[str, Any] = {}
    if args.config:
        data = load_grid_yaml(resolve_config(args.config), resolve_config)
    if args.name:
        data["name"] = args.name
    if args.tasks:
        data["tasks"] = [task_from_label(t, args.demo_noise) for t in args.tasks]
    elif args.demo_noise is not None:
        data["tasks"] = [{"task": t, "demo_noise": args.demo_noise}
                         for t, _ in parse_tasks(data.get("tasks") or [])]
    for key in ("agents", "seeds"):
        if getattr(args, key):
            data[key] = getattr(args, key)
    protocol = dict(data.get("protocol") or {})
    for key in ("env_steps", "minutes", "preset", "recipe", "robot", "last_n", "episode_steps",
                "device"):
        if getattr(args, key) is not None:
            protocol[key] = getattr(args, key)
    data["protocol"] = protocol
    data.setdefault("name", "default")
    return grid_from_dict(data)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", help="grid YAML (a path or a name in myoe_lab/config)")
    parser.add_argument("--name", help="sweep name (directory under --root)")
    parser.add_argument("--tasks", nargs="+")
    parser.add_argument("--agents", nargs="+")
    parser.add_argument("--seeds", nargs="+", type=int)
    parser.add_argument("--demo-noise", type=float, help="demo noise std for every task")
    parser.add_argument("--env-steps", type=int)
    parser.add_argument("--minutes", type=float)
    parser.add_argument("--preset")
    parser.add_argument("--recipe", help=f"{DEFAULT_RECIPE} (default), bootstrap or paper")
    parser.add_argument("--robot")
    parser.add_argument("--device")
    parser.add_argument("--last-n", type=int)
    parser.add_argument("--episode-steps", type=int)
    parser.add_argument("--torch-threads", type=int,
                        default=int(os.environ.get("OMP_NUM_THREADS", "1")),
                        help="OMP_NUM_THREADS of the runs' nodes (default 1, or the caller's "
                        "OMP_NUM_THREADS): on a shared 2-core machine two torch threads per node "
                        "stall whenever other processes hold the cores (docs/bench.txt)")
    parser.add_argument("--root", default="runs/sweeps", help="sweeps live in <root>/<name>")
    parser.add_argument("--jobs", type=int, default=0, help="cells at once, each with one "
                        "torch thread and a ROS domain of its own (default: one per core for an "
                        "in-process grid, which measured 1.55x the throughput of one cell at a "
                        "time with 2 threads, docs/bench.txt; 1 for the graph's)")
    parser.add_argument("--ray", nargs="?", const="", metavar="ADDRESS", help="run the cells "
                        "as tasks of the Ray cluster at ADDRESS (HOST:PORT), or without ADDRESS "
                        "of a local Ray on 127.0.0.1 started for the sweep and stopped with it; "
                        "--jobs cells at once (default: a local Ray's cores, a cluster's CPUs), "
                        "each cell's files written under --root here as without it. In-process "
                        "grids only. Ray is an optional extra: ./myoe setup installs it")
    parser.add_argument("--dry-run", action="store_true", help="list the cells and the "
                        "estimated time; run nothing")
    parser.add_argument("--steps-per-s", type=float, help="training env steps/s for the "
                        "estimate (default: measured per agent on this sweep's finished runs, "
                        f"else {DEFAULT_STEPS_PER_S:g})")
    args = parser.parse_args(argv)
    if args.jobs < 0:
        parser.error(f"--jobs must be 0 (one per core for an in-process grid) or more, got "
                     f"{args.jobs}")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    try:
        grid = grid_from_args(args)
        root = Path(args.root) / grid.name
        if args.dry_run:
            from myoe_agent.core.conf.config import AGENTS

            rates = {} if args.steps_per_s else measured_rates(root)
            print(describe(grid, root, plan(grid, root), args.steps_per_s or DEFAULT_STEPS_PER_S,
                           rates, set(AGENTS)))
            return 0
        if args.ray is not None:  # before anything starts: a graph grid, Ray missing
            from myoe_lab import sweep_ray
            sweep_ray.check(grid, args.ray)
        domain = claim_domain_id()  # held by the sweep; every run of it inherits the claim
        os.environ["OMP_NUM_THREADS"] = str(args.torch_threads)
        print(f"[sweep] ROS_DOMAIN_ID {domain} (held for this sweep), OMP_NUM_THREADS "
              f"{args.torch_threads} in every node", flush=True)
        found = launch.foreign_nodes()  # every cell's graph would refuse to start
        if found:
            raise launch.ForeignNodesError(found)
        start = time.monotonic()
        if args.ray is not None:
            with sweep_ray.cluster(args.ray, args.jobs, args.torch_threads, RUNNING,
                                   evaluate_argv) as cells:
                counts = run_sweep(grid, root, runner=cells, jobs=cells.jobs)
        else:
            jobs = args.jobs or (len(os.sched_getaffinity(0))
                                 if grid.protocol.get("runner") == "in_process" else 1)
            counts = run_sweep(grid, root, jobs=jobs)
    except (ValueError, launch.ForeignNodesError) as err:
        print(f"sweep: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("\nsweep: interrupted; call it again to resume", file=sys.stderr)
        return 130
    busy = f", {counts['busy']} running in another sweep" if counts["busy"] else ""
    print(f"[sweep] {grid.name}: {counts['done']} cells were done, ran {counts['ran']} "
          f"({counts['failed']} failed{busy}) in {format_duration(time.monotonic() - start)}; "
          f"report: ./myoe run myoe_lab report {root}", flush=True)
    return 1 if counts["failed"] else 0


if __name__ == "__main__":
    sys.exit(main())
