"""The real-arm table (issue 31): one row per finished cell of the real-arm grids, the table
beside the paper's, and the learning curves.

  ./myoe run myoe_lab real_arm_table docs/results/real-arm

Reads ROOT/<grid>/<task>/<agent>/seed<k>/run.json and results.csv of the cells that ran their
whole budget (sweep_real_arm_sevenbot.yaml, sweep_real_arm_px100.yaml) and writes, in ROOT:
  summary.csv        task, agent, seed, episodes, demos, demo_steps, shaking, success_last20,
                     return_last20, wall_s, cpu, precision, git_commit
  table.md           per task and agent: success over the last 20 training episodes (mean ±
                     std over seeds, and the IQM with its 95 % stratified bootstrap CI where
                     rliable is installed), the return over them, the paper's figures beside
  learning_curves.png  success of the training episodes (a moving mean over 20), mean over
                     seeds, one panel per task
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
from pathlib import Path

import numpy as np

from myoe_lab import aggregate, episode_log

COLUMNS = ("task", "agent", "seed", "episodes", "demos", "demo_steps", "shaking",
           "success_last20", "return_last20", "wall_s", "cpu", "precision", "git_commit")
WINDOW = 20
NAMES = {"myoe": "MYOE", "dreamer_bc": "Drm-BC", "ppo_bc": "PPO-BC", "mbc_rnn": "MBC-RNN",
         "laifo": "LAIfO"}
# the paper's real-arm tables: success over the last 20 episodes (mean ± std over 4 trials),
# and for picking the cumulative reward of an episode (its own reward, not this project's
# sparse success - 1)
PAPER = {
    "reach": {"myoe": "0.34 ± 0.11", "dreamer_bc": "0.17 ± 0.01", "ppo_bc": "0.29 ± 0.11",
              "mbc_rnn": "0.00 ± 0.00"},
    "px100-block-picking": {"myoe": "0.89 ± 0.05 (reward 80.78 ± 4.48)",
                            "dreamer_bc": "0.81 ± 0.05 (72.34 ± 4.93)",
                            "ppo_bc": "0.78 ± 0.06 (66.78 ± 6.30)",
                            "laifo": "0.79 ± 0.06 (67.96 ± 6.19)"},
}
TASK_TITLES = {"reach": "7Bot reach (sevenbot_driver, emulated controller)",
               "px100-block-picking": "PX100 block picking (px100_driver on the physics twin)"}


def cell(run_json: Path) -> dict | None:
    """A summary row of a cell that ran its whole episode budget; None otherwise."""
    s = json.loads(run_json.read_text())
    p = s["protocol"]
    if s.get("interrupted") or s.get("failed_node") or s["train_episodes"] < p["episodes"]:
        return None
    return {"_dir": run_json.parent, "task": p["task"], "agent": p["agent"], "seed": p["seed"],
            "episodes": s["train_episodes"], "demos": p["demos"],
            "demo_steps": p["episode_steps"], "shaking": p["demo_shaking"],
            "success_last20": s["success_last_n"], "return_last20": s["return_last_n"],
            "wall_s": s["wall_s"], "cpu": s.get("cpu", ""), "precision": s.get("precision", ""),
            "git_commit": s["git"]}


def collect(root: Path) -> tuple[list[dict], list[Path]]:
    """The finished cells' rows (by task, agent, seed) and the run.json files left out."""
    rows, left = [], []
    for path in sorted(root.glob("*/*/*/seed*/run.json")):
        row = cell(path)
        (rows.append(row) if row else left.append(path))
    order = {a: i for i, a in enumerate(NAMES)}
    rows.sort(key=lambda r: (r["task"], order.get(r["agent"], 99), r["seed"]))
    return rows, left


def markdown(rows: list[dict], left: list[Path]) -> str:
    by = {}
    for r in rows:
        by.setdefault((r["task"], r["agent"]), []).append(r)
    intervals = aggregate.iqm_with_ci({f"{t}/{a}": np.array([[c["success_last20"]] for c in cs])
                                       for (t, a), cs in by.items()})
    lines = []
    for task in dict.fromkeys(t for t, _ in by):
        lines += [f"### {TASK_TITLES.get(task, task)}", "",
                  f"| agent | seeds | success, last {WINDOW} (mean ± std) | IQM [95 % CI] | "
                  f"return, last {WINDOW} | per seed | paper |",
                  "|---|---|---|---|---|---|---|"]
        for (t, agent), cs in by.items():
            if t != task:
                continue
            success = np.array([c["success_last20"] for c in cs])
            returns = np.array([c["return_last20"] for c in cs])
            ci = "rliable not installed"
            if intervals is not None:
                mid, low, high = intervals[f"{t}/{agent}"]
                ci = f"{mid:.2f} [{low:.2f}, {high:.2f}]"
            lines.append(f"| {NAMES.get(agent, agent)} | {len(cs)} | {success.mean():.2f} ± "
                         f"{success.std():.2f} | {ci} | {returns.mean():.2f} ± "
                         f"{returns.std():.2f} | "
                         f"{' '.join(f'{v:.2f}' for v in success)} | "
                         f"{PAPER.get(task, {}).get(agent, '-')} |")
        lines.append("")
    if left:
        lines.append(f"Not in the table ({len(left)}, unfinished or failed): " +
                     ", ".join(str(p.parent) for p in left))
    return "\n".join(lines) + "\n"


def moving_success(rows: list[episode_log.EpisodeRow]) -> np.ndarray:
    """Success of the training episodes as a moving mean over the last WINDOW (fewer early)."""
    success = np.array([r.success for r in rows if r.mode == "train"], float)
    sums = np.cumsum(success)
    counts = np.minimum(np.arange(1, len(success) + 1), WINDOW)
    before = np.concatenate([np.zeros(WINDOW), sums])[:len(success)]
    return (sums - before) / counts


def curves(rows: list[dict]) -> dict[str, dict[str, list[np.ndarray]]]:
    """task -> agent -> the moving success of each finished cell's training episodes."""
    out: dict[str, dict[str, list[np.ndarray]]] = {}
    for r in rows:  # results.csv, or its grid's pack (pack_results)
        out.setdefault(r["task"], {}).setdefault(r["agent"], []).append(
            moving_success(episode_log.read_csv(r["_dir"] / "results.csv")))
    return out


def plot(curves_by_task: dict[str, dict[str, list[np.ndarray]]], out: Path) -> Path:
    """One panel per task, one line per agent: the mean over its cells' curves."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(curves_by_task), figsize=(6 * len(curves_by_task), 4),
                             squeeze=False)
    for ax, (task, agents) in zip(axes[0], curves_by_task.items()):
        for agent, cs in agents.items():
            n = min(len(c) for c in cs)
            ax.plot(np.arange(1, n + 1), np.mean([c[:n] for c in cs], axis=0),
                    label=f"{NAMES.get(agent, agent)} ({len(cs)} seeds)")
        ax.set_title(TASK_TITLES.get(task, task), fontsize=10)
        ax.set_xlabel("training episode")
        ax.set_ylabel(f"success (moving mean over {WINDOW})")
        ax.set_ylim(-0.02, 1.02)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out, dpi=100)
    plt.close(fig)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("root", type=Path, help="the real-arm grids' root, e.g. "
                        "docs/results/real-arm")
    args = parser.parse_args(argv)
    rows, left = collect(args.root)
    if not rows:
        print(f"real_arm_table: no finished cell under {args.root}", file=sys.stderr)
        return 1
    with open(args.root / "summary.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)
    (args.root / "table.md").write_text(markdown(rows, left))
    png = plot(curves(rows), args.root / "learning_curves.png")
    print(f"[real_arm_table] {len(rows)} cells ({len(left)} left out) -> "
          f"{args.root / 'summary.csv'}, table.md, {png}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
