"""Reports: a sweep's runs as the paper's tables and as learning curves.

  ./myoe run myoe_lab report runs/sweeps/metaworld --bc-floor docs/bc_floor.csv \
      --out docs/results

Reads every run.json (and its results.csv) under the given directories; groups runs by
benchmark, task (with its demo noise) and agent; writes <out>/tables.md, a markdown table per
benchmark (rows tasks, columns agents, cells the mean ± std over seeds of each run's success over
its last N eval episodes, the best mean in bold, and the BC floor as its own column when a
bc_floor CSV is given), and <out>/curves/<benchmark>_<task>.png, success rate and return of the
eval rounds against training env steps, one line per agent, the mean over seeds with a shaded
band (min..max, or ±std). Runs that were interrupted or lost a node are left out and listed.

Runs of several sweeps in one table, each as its own column (an option set against another):

  ./myoe run myoe_lab report --column mbc=docs/results/metaworld-100k:mbc \
      --column drawn=docs/results/metaworld-100k-selfimit-drawn:myoe \
      --bc-floor docs/bc_floor.csv --tally mbc --out docs/results/metaworld-100k-compare

`--column NAME=PATH[:AGENT]` labels the runs under PATH (of AGENT only, when given) NAME instead
of their agent. `--tally REF` (with `--bc-floor`) adds under each table, per column, on how many
of the rows it has runs its mean is 0.2 or more above the BC floor's mean, and at or above
column REF's mean: the bars of the issue that asks MYOE to beat behaviour cloning.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from myoe_lab import episode_log
from myoe_lab.sweep_grid import task_label

BENCHMARKS = {"metaworld": "Meta-World", "robosuite": "robosuite", "kitchen": "Franka Kitchen",
              "pointmass": "Point mass"}


@dataclasses.dataclass
class RunSummary:
    """What the report needs of one run directory."""

    run_dir: Path
    robot: str
    task: str
    demo_noise: float
    agent: str
    seed: int
    success: float
    last_n_episodes: int
    last_n: int
    eval_episodes: int
    train_env_steps: int
    complete: bool
    wall_s: float = float("nan")
    phases: dict[str, float] | None = None  # in-process runs: run.json's phases
    facts: dict[str, object] = dataclasses.field(default_factory=dict)

    @property
    def label(self) -> str:
        return task_label(self.task, self.demo_noise)

    @property
    def benchmark(self) -> str:
        return BENCHMARKS.get(self.robot, self.robot)


def read_run(run_dir: Path) -> RunSummary:
    """The summary of a run directory from its run.json."""
    data = json.loads((run_dir / "run.json").read_text())
    p = data["protocol"]
    return RunSummary(run_dir=run_dir, robot=p["robot"], task=p["task"],
                      demo_noise=float(p.get("demo_noise", 0.0)), agent=p["agent"],
                      seed=int(p["seed"]), success=float(data["success_last_n"]),
                      last_n_episodes=int(data["last_n_episodes"]), last_n=int(p["last_n"]),
                      eval_episodes=int(p["eval_episodes"]),
                      train_env_steps=int(data["train_env_steps"]),
                      complete=not data.get("interrupted") and not data.get("failed_node"),
                      wall_s=float(data.get("wall_s", float("nan"))), phases=data.get("phases"),
                      facts={k: data[k] for k in FACTS if k in data})


FACTS = ("cpu", "precision", "threads", "concurrent_cells")


def phase_table(runs: list[RunSummary]) -> str:
    """Where each run's wall time went (run.json's phases, in-process runs only): minutes per
    phase and its share of the wall time, with the machine facts; "" when no run has them."""
    from myoe_lab.run_facts import PHASES
    timed = [r for r in runs if r.phases]
    if not timed:
        return ""
    names = [p.removesuffix("_s") for p in PHASES]
    lines = ["## Where the time went\n",
             "Minutes per phase of each in-process run (share of its wall time in brackets); "
             "cpu, precision, torch threads and the most runs sharing the machine at once.\n",
             "| run | wall min | " + " | ".join(names) + " | cpu | precision | threads | cells |",
             "|" + "---|" * (len(names) + 6)]
    for r in timed:
        cells = [f"{r.phases.get(p, 0.0) / 60:.1f} ({r.phases.get(p, 0.0) / r.wall_s:.0%})"
                 if r.wall_s > 0 else f"{r.phases.get(p, 0.0) / 60:.1f}" for p in PHASES]
        facts = [str(r.facts.get(k, "-")) for k in FACTS]
        lines.append(f"| {r.label} {r.agent} seed {r.seed} | {r.wall_s / 60:.1f} | "
                     + " | ".join(cells + facts) + " |")
    return "\n".join(lines) + "\n"


def find_runs(paths: Iterable[str | Path]) -> list[RunSummary]:
    """Every run under `paths` (run directories or directories above them), sorted."""
    runs = []
    for path in paths:
        path = Path(path)
        if not path.exists():
            raise ValueError(f"no such run or sweep directory: {path}")
        for found in sorted(path.rglob("run.json")):
            runs.append(read_run(found.parent))
    if not runs:
        raise ValueError(f"no run.json under {', '.join(map(str, paths))}")
    return sorted(runs, key=lambda r: (r.benchmark, r.label, r.agent, r.seed))


def mean_std(values: list[float]) -> tuple[float, float]:
    """Mean and (population) standard deviation over seeds; NaN values count as missing."""
    arr = np.asarray([v for v in values if not np.isnan(v)], np.float64)
    if arr.size == 0:
        return float("nan"), float("nan")
    return float(arr.mean()), float(arr.std())


def group(runs: list[RunSummary]) -> dict[str, dict[str, dict[str, list[RunSummary]]]]:
    """benchmark -> task label -> agent -> complete runs (in seed order)."""
    out: dict[str, dict[str, dict[str, list[RunSummary]]]] = {}
    for r in runs:
        if r.complete:
            out.setdefault(r.benchmark, {}).setdefault(r.label, {}).setdefault(
                r.agent, []).append(r)
    return out


def column_runs(spec: str) -> list[RunSummary]:
    """The runs of one `--column NAME=PATH[:AGENT]`, their agent replaced by NAME."""
    name, eq, where = spec.partition("=")
    if not eq or not name or not where:
        raise ValueError(f"--column wants NAME=PATH[:AGENT], got {spec!r}")
    path, _, agent = where.partition(":")
    runs = [r for r in find_runs([path]) if not agent or r.agent == agent]
    if not runs:
        raise ValueError(f"--column {name}: no run of agent {agent!r} under {path}")
    return [dataclasses.replace(r, agent=name) for r in runs]


def bc_floor_stats(path: str | Path | None) -> dict[str, tuple[float, float]]:
    """task label -> (mean, std) of the BC floor CSV (bc_floor tool), matched on demo noise."""
    if path is None:
        return {}
    from myoe_lab.bc_floor import floor_by_task, read_csv

    results = read_csv(path)
    out = {}
    for noise in sorted({r.noise for r in results}):
        for task, (mean, std) in floor_by_task(results, noise).items():
            out[task_label(task, noise)] = (mean, std)
    return out


def bc_floor_cells(path: str | Path | None) -> dict[str, str]:
    """task label -> "mean ± std" of the BC floor CSV, as the table's column shows it."""
    return {label: f"{mean:.2f} ± {std:.2f}" for label, (mean, std) in
            bc_floor_stats(path).items()}


def agent_order(tasks: dict[str, dict[str, list[RunSummary]]], first: list[str]) -> list[str]:
    seen = {a for agents in tasks.values() for a in agents}
    return [a for a in dict.fromkeys(first) if a in seen] + sorted(seen - set(first))


def markdown_table(tasks: dict[str, dict[str, list[RunSummary]]], agents: list[str],
                   floor: dict[str, str]) -> str:
    """One benchmark's table: best mean per row in bold (ties all bold)."""
    with_floor = any(label in floor for label in tasks)
    head = ["task"] + (["BC floor"] if with_floor else []) + agents
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for label in sorted(tasks):
        stats = {a: mean_std([r.success for r in tasks[label].get(a, [])]) for a in agents}
        means = [m for m, _ in stats.values() if not np.isnan(m)]
        best = max(means) if means else None
        cells = [label] + ([floor.get(label, "–")] if with_floor else [])
        for agent in agents:
            mean, std = stats[agent]
            if np.isnan(mean):
                cells.append("–")
                continue
            seeds = len(tasks[label][agent])
            text = f"{mean:.2f} ± {std:.2f}" if seeds > 1 else f"{mean:.2f}"  # 1 seed: no spread
            text += f" ({seeds})" if seeds != max_seeds(tasks) else ""
            cells.append(f"**{text}**" if np.isclose(mean, best) else text)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def max_seeds(tasks: dict[str, dict[str, list[RunSummary]]]) -> int:
    return max(len(runs) for agents in tasks.values() for runs in agents.values())


def tables(runs: list[RunSummary], floor: dict[str, str], first_agents: list[str]) -> str:
    """The markdown of every benchmark's table, with a line on what the cells are."""
    parts = []
    for benchmark, tasks in sorted(group(runs).items()):
        agents = agent_order(tasks, first_agents)
        chosen = [r for agents_ in tasks.values() for rs in agents_.values() for r in rs]
        n = sorted({r.last_n for r in chosen})
        got = sorted({r.last_n_episodes for r in chosen})
        had = str(got[0]) if len(got) == 1 else f"{got[0]}-{got[-1]}"
        parts.append(f"## {benchmark}\n\nSuccess rate over the last {'/'.join(map(str, n))} "
                     f"eval episodes (runs had {had}), mean ± std over "
                     f"{max_seeds(tasks)} seeds (a number in brackets: fewer seeds; no "
                     "± for one seed); best mean in bold.\n\n" +
                     markdown_table(tasks, agents, floor))
    left_out = [r for r in runs if not r.complete]
    if left_out:
        parts.append("Left out (interrupted or a node died): " +
                     ", ".join(str(r.run_dir) for r in left_out) + "\n")
    return "\n".join(parts)


def tally(runs: list[RunSummary], floor: dict[str, tuple[float, float]], reference: str,
          first_agents: list[str], margin: float = 0.2) -> str:
    """Per benchmark and column: the rows (of those it has runs on) where its mean over seeds is
    `margin` or more above the BC floor's mean, and where it is at or above the mean of column
    `reference` (unrounded means, so a row can pass that shows the same two decimals)."""
    grouped = sorted(group(runs).items())
    columns = {a for _, tasks in grouped for agents in tasks.values() for a in agents}
    if reference not in columns:
        raise ValueError(f"--tally {reference}: no such column ({', '.join(sorted(columns))})")
    parts = []
    for benchmark, tasks in grouped:
        agents = agent_order(tasks, first_agents)
        full = max_seeds(tasks)
        lines = [f"Against the bars ({benchmark}; means over the seeds run, BC floor + "
                 f"{margin:g} and `{reference}`):"]
        for agent in agents:
            if agent == reference:
                continue
            rows = sorted(label for label in tasks if agent in tasks[label])
            mean = {label: mean_std([r.success for r in tasks[label][agent]])[0]
                    for label in rows}
            floor_rows = [label for label in rows if label in floor]
            above = [label for label in floor_rows
                     if mean[label] >= floor[label][0] + margin - 1e-9]
            ref_rows = [label for label in rows if reference in tasks[label]]
            level = [label for label in ref_rows if mean[label] >= mean_std(
                [r.success for r in tasks[label][reference]])[0] - 1e-9]
            few = [label for label in rows if len(tasks[label][agent]) < full]
            lines.append(
                f"- `{agent}`: {margin:g} or more above the floor on {len(above)} of "
                f"{len(floor_rows)} rows ({', '.join(above) or 'none'}); at or above "
                f"`{reference}` on {len(level)} of {len(ref_rows)} ({', '.join(level) or 'none'})"
                + (f"; fewer than {full} seeds on {len(few)} ({', '.join(few)})" if few else ""))
        parts.append("\n".join(lines) + "\n")
    return "\n".join(parts)


def eval_curve(run: RunSummary) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training env steps at each complete eval round's end, its success rate and mean return."""
    rows = episode_log.read_csv(run.run_dir / "results.csv")
    train_steps, at = 0, []
    for row in rows:
        if row.mode == "train":
            train_steps += row.length
        elif row.mode == "eval":
            at.append(train_steps)
    rounds = episode_log.eval_rounds(rows, run.eval_episodes)
    k = run.eval_episodes
    x = np.asarray([at[(i + 1) * k - 1] for i in range(len(rounds))], np.float64)
    return x, np.asarray([r[1] for r in rounds]), np.asarray([r[2] for r in rounds])


def seed_band(curves: list[tuple[np.ndarray, np.ndarray]], band: str, points: int = 60):
    """Curves of several seeds on one grid of env steps (the range every seed covers): the
    mean and the band's low and high edges."""
    curves = [(x, y) for x, y in curves if len(x)]
    if not curves:
        return None
    lo_x, hi_x = max(x[0] for x, _ in curves), min(x[-1] for x, _ in curves)
    grid = np.linspace(lo_x, hi_x, points) if hi_x > lo_x else np.asarray([hi_x])
    ys = np.stack([np.interp(grid, x, y) for x, y in curves])
    mean = ys.mean(0)
    if band == "std":
        return grid, mean, mean - ys.std(0), mean + ys.std(0)
    return grid, mean, ys.min(0), ys.max(0)


def plot_task(benchmark: str, label: str, agents: dict[str, list[RunSummary]],
              order: list[str], path: Path, band: str = "minmax") -> Path:
    """Success rate and return against training env steps, one line per agent."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for agent in order:
        if agent not in agents:
            continue
        curves = [eval_curve(r) for r in agents[agent]]
        for ax, column in zip(axes, (1, 2)):
            drawn = seed_band([(c[0], c[column]) for c in curves], band)
            if drawn is None:
                continue
            grid, mean, low, high = drawn
            seeds = f"{len(curves)} seed" + ("s" if len(curves) > 1 else "")
            (line,) = ax.plot(grid, mean, label=f"{agent} ({seeds})")
            ax.fill_between(grid, low, high, color=line.get_color(), alpha=0.2)
    axes[0].set(ylabel="eval success rate", ylim=(-0.05, 1.05),
                title=f"{benchmark}: {label}")
    axes[1].set(ylabel="eval episode return", title="return")
    for ax in axes:
        ax.set_xlabel("training env steps")
        ax.grid(alpha=0.3)
        ax.legend(loc="best", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_all(runs: list[RunSummary], out_dir: Path, first_agents: list[str],
             band: str = "minmax") -> list[Path]:
    paths = []
    for benchmark, tasks in sorted(group(runs).items()):
        for label, agents in sorted(tasks.items()):
            name = f"{benchmark}_{label}".replace(" ", "-").replace("+", "_")
            paths.append(plot_task(benchmark, label, agents, agent_order(tasks, first_agents),
                                   out_dir / "curves" / f"{name}.png", band))
    return paths


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", help="sweep directories or run directories")
    parser.add_argument("--column", action="append", default=[], metavar="NAME=PATH[:AGENT]",
                        help="the runs under PATH (of AGENT only) as a column NAME; repeatable")
    parser.add_argument("--tally", metavar="REF", help="with --bc-floor: per column, the rows "
                        "0.2 or more above the floor and at or above column REF")
    parser.add_argument("--bc-floor", help="a bc_floor CSV: adds the BC-floor column")
    parser.add_argument("--out", help="output directory (default: <first path>/report)")
    parser.add_argument("--band", choices=("minmax", "std"), default="minmax",
                        help="shaded band over seeds in the curves")
    parser.add_argument("--agents", nargs="*", default=["myoe", "dreamer_bc", "ppo_bc", "laifo",
                                                        "mbc", "mbc_rnn", "mbc_vae"],
                        help="column order (others follow, sorted)")
    args = parser.parse_args(argv)
    if not args.paths and not args.column:
        parser.error("give sweep or run directories, or --column")
    if args.tally and not args.bc_floor:
        parser.error("--tally needs --bc-floor")
    names = [spec.partition("=")[0] for spec in args.column]
    order = args.agents + names if args.paths else names  # columns alone: in the order given
    try:
        runs = find_runs(args.paths) if args.paths else []
        for spec in args.column:
            runs.extend(column_runs(spec))
        text = tables(runs, bc_floor_cells(args.bc_floor), order)
        if timed := phase_table(runs):
            text += "\n" + timed
        if args.tally:
            text += "\n" + tally(runs, bc_floor_stats(args.bc_floor), args.tally, order)
    except (ValueError, KeyError, json.JSONDecodeError) as err:
        print(f"report: {err}", file=sys.stderr)
        return 2
    first = args.paths[0] if args.paths else args.column[0].partition("=")[2].partition(":")[0]
    out = Path(args.out) if args.out else Path(first) / "report"
    out.mkdir(parents=True, exist_ok=True)
    (out / "tables.md").write_text(text)
    pngs = plot_all(runs, out, args.agents, args.band)
    print(text)
    print(f"report: {len(runs)} runs; wrote {out / 'tables.md'} and {len(pngs)} plots in "
          f"{out / 'curves'}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
