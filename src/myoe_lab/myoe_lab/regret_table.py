"""The regret study's cell table (issue 29): one row per finished cell, and the start, end and
online gain per task and variant.

  ./myoe run myoe_lab regret_table docs/results/regret

Reads every run.json under the given directories and writes <first dir>/summary.csv (or
--summary), one row per cell with the columns of SUMMARY_COLUMNS: what ran (task, demo noise,
agent, seed, recipe, the per-cell overrides as JSON, `{}` when none, and config_sha, the hash of
the agent config that preset, agent, recipe and overrides resolve to), what it measured (train
env steps, eval episodes, success over the first and the last 100 eval episodes) and where
(wall time, cpu, precision, torch threads, concurrent cells, git commit). It prints, and writes
to <first dir>/table.md (or --markdown), per task the mean over seeds of the first 100, the last
100 and their difference (the online gain) for each variant: the agent, with its overrides in
brackets when it has any. Interrupted cells and cells that lost a node are left out and named.
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

SUMMARY_COLUMNS = ("task", "noise", "agent", "seed", "recipe", "overrides", "config_sha",
                   "train_env_steps", "eval_episodes", "success_first100", "success_last100",
                   "wall_s", "cpu", "precision", "threads", "concurrent_cells", "git_commit")
WINDOW = 100  # the first and the last 100 eval episodes


def cell_row(run_dir: Path) -> dict | None:
    """The summary row of one cell, or None when it did not finish."""
    from myoe_agent.core.conf.config import config_hash, load_config
    data = json.loads((run_dir / "run.json").read_text())
    if data.get("interrupted") or data.get("failed_node"):
        return None
    p = data["protocol"]
    if int(p["last_n"]) != WINDOW:
        raise ValueError(f"{run_dir}: the table reads the first and last {WINDOW} eval "
                         f"episodes, this cell's protocol last_n is {p['last_n']}")
    overrides = json.loads(p.get("config_overrides") or "{}")
    config = load_config(p["preset"], p["agent"], overrides=overrides, recipe=p["recipe"])
    return {"task": p["task"], "noise": float(p.get("demo_noise", 0.0)), "agent": p["agent"],
            "seed": int(p["seed"]), "recipe": p["recipe"],
            "overrides": json.dumps(overrides, sort_keys=True), "config_sha": config_hash(config),
            "train_env_steps": int(data["train_env_steps"]),
            "eval_episodes": int(data["eval_episodes"]),
            "success_first100": float(data["success_first_n"]),
            "success_last100": float(data["success_last_n"]), "wall_s": float(data["wall_s"]),
            "cpu": data.get("cpu", ""), "precision": data.get("precision", ""),
            "threads": data.get("threads", ""),
            "concurrent_cells": data.get("concurrent_cells", ""),
            "git_commit": data.get("git", "")}


def collect(paths: list[Path]) -> tuple[list[dict], list[Path]]:
    """The rows of every finished cell under `paths` (sorted) and the cells left out."""
    rows, left_out = [], []
    for path in paths:
        if not path.exists():
            raise ValueError(f"no such directory: {path}")
        for found in sorted(path.rglob("run.json")):
            row = cell_row(found.parent)
            if row is None:
                left_out.append(found.parent)
            else:
                rows.append(row)
    rows.sort(key=lambda r: (r["task"], r["noise"], r["agent"], r["overrides"], r["seed"]))
    return rows, left_out


def variant(row: dict) -> str:
    """The agent, with its overrides when it has any."""
    overrides = json.loads(row["overrides"])
    if not overrides:
        return row["agent"]
    return row["agent"] + " [" + ", ".join(f"{k}: {v}" for k, v in overrides.items()) + "]"


def markdown(rows: list[dict], left_out: list[Path]) -> str:
    """Per task: mean over seeds of the first 100, the last 100 and the gain, per variant."""
    groups: dict[tuple, dict[str, list[dict]]] = defaultdict(lambda: defaultdict(list))
    for row in rows:
        groups[(row["task"], row["noise"])][variant(row)].append(row)
    lines = [f"Success over the first {WINDOW} eval episodes (from right after pretraining) and "
             f"the last {WINDOW}, mean over seeds (each seed's value in brackets), and the online "
             "gain (last minus first).", "",
             "| task | variant | seeds | train env steps | first 100 | last 100 | gain |",
             "|---|---|---|---|---|---|---|"]
    for (task, noise), variants in sorted(groups.items()):
        label = task + (f" (demo noise {noise})" if noise else "")
        for name, cells in sorted(variants.items()):
            first = [c["success_first100"] for c in cells]
            last = [c["success_last100"] for c in cells]
            gain = [b - a for a, b in zip(first, last)]
            steps = sorted({c["train_env_steps"] for c in cells})
            lines.append(f"| {label} | {name} | {', '.join(str(c['seed']) for c in cells)} | "
                         f"{'/'.join(map(str, steps))} | {_cell(first)} | {_cell(last)} | "
                         f"{_cell(gain, signed=True)} |")
    if left_out:
        lines += ["", "Left out (interrupted or a node died): " +
                  ", ".join(str(p) for p in left_out)]
    return "\n".join(lines) + "\n"


def _cell(values: list[float], signed: bool = False) -> str:
    fmt = "{:+.2f}" if signed else "{:.2f}"
    text = fmt.format(float(np.mean(values)))
    if len(values) > 1:
        text += " (" + ", ".join(fmt.format(v) for v in values) + ")"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path, help="directories holding cells")
    parser.add_argument("--summary", type=Path, help="default <first dir>/summary.csv")
    parser.add_argument("--markdown", type=Path, help="default <first dir>/table.md")
    args = parser.parse_args(argv)
    try:
        rows, left_out = collect(args.paths)
    except (ValueError, KeyError, json.JSONDecodeError) as err:
        print(f"regret_table: {err}", file=sys.stderr)
        return 2
    if not rows:
        print(f"regret_table: no finished cell under {', '.join(map(str, args.paths))}",
              file=sys.stderr)
        return 2
    summary = args.summary or args.paths[0] / "summary.csv"
    with summary.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=SUMMARY_COLUMNS)
        writer.writeheader()
        writer.writerows(rows)
    text = markdown(rows, left_out)
    (args.markdown or args.paths[0] / "table.md").write_text(text)
    print(text, flush=True)
    print(f"regret_table: {len(rows)} cells in {summary}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
