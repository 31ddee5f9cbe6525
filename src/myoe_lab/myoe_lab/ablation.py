"""What each part of the demo bootstrap buys: named config variants, learned in-process.

  ./myoe run myoe_lab ablation --config ablation_button_press.yaml            # resumable
  ./myoe run myoe_lab ablation --config ablation_button_press.yaml --dry-run  # the cells

Each cell (variant, task, seed) builds the agent of `recipe` + the variant's overrides, records
the five demos with the task's scripted expert, then runs `myoe_lab.train_online` for a
fixed number of training env steps (so a fixed number of updates; one evaluation episode every
`eval_every` training episodes). Two figures per cell: the eval success of the policy right
after pretraining (`pretrain_eval` episodes, before any episode of its own) and the success over
the last `last_n` evaluation episodes, with the first training step at which a window of
`window` evaluation episodes reached 0.8. Everything runs in one process on one core (no
ROS graph: the same updates per env step as the graph's ratio, none of its timing). Each cell's
result is a JSON file in the output folder, so a second call only runs the missing cells;
table.md and table.csv summarise them.

The config YAML:
  recipe: paper                       # the base every variant's overrides go on
  preset: cpu
  tasks: [button-press-v3]
  seeds: [0]
  env_steps: 20000
  variants:                           # in order; each usually adds one change to the one before
    paper: {}
    pretrain: {runtime.pretrain_updates: 300}
    drm_bc: {agent: dreamer_bc}       # `agent` (default myoe) and `recipe` (default the one
                                      # above) pick the algorithm; the rest are config overrides

`--variants a b`, `--tasks`, `--seeds` run only those cells (two processes with different
variants can share one output folder: a cell is written whole, and the table is rebuilt from
every cell there).
"""

from __future__ import annotations

import argparse
import csv
import json
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

FIELDS = ("variant", "agent", "task", "seed", "env_steps", "updates", "pretrain_eval",
          "success_last_n", "first_step_at_0.8", "wall_s")


def load_settings(path: str) -> dict[str, Any]:
    import yaml

    from myoe_lab.sweep_grid import resolve_config

    data = yaml.safe_load(Path(resolve_config(path)).read_text()) or {}
    defaults = {"recipe": "paper", "preset": "cpu", "robot": "metaworld", "tasks": [],
                "seeds": [0], "env_steps": 20_000, "episode_steps": 150, "eval_every": 2,
                "pretrain_eval": 20, "last_n": 20, "window": 10, "variants": {}}
    unknown = sorted(set(data) - set(defaults))
    if unknown:
        raise ValueError(f"unknown keys {unknown} in {path}; valid: {sorted(defaults)}")
    settings = {**defaults, **data}
    if not settings["tasks"] or not settings["variants"]:
        raise ValueError(f"{path} needs tasks and variants")
    return settings


def variant_config(variant: dict[str, Any] | None,
                   recipe: str) -> tuple[str, str, dict[str, Any]]:
    """(agent, recipe, config overrides) of a variant."""
    overrides = dict(variant or {})
    return str(overrides.pop("agent", "myoe")), str(overrides.pop("recipe", recipe)), overrides


def run_cell(s: dict[str, Any], variant: str, task: str, seed: int) -> dict[str, Any]:
    import torch

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.loops.local_runner import agent_episode
    from myoe_agent.core.runtime.agent import Agent
    from myoe_lab.bc_floor import EVAL_SEED_OFFSET
    from myoe_lab.train_online import train_online
    from myoe_sim_bridge.envs.registry import make_env
    from myoe_sim_bridge.experts.registry import make_expert

    torch.set_num_threads(1)
    agent_name, recipe, overrides = variant_config(s["variants"][variant], s["recipe"])
    config = load_config(s["preset"], agent_name, overrides, recipe=recipe)
    env = make_env(s["robot"], task, seed=seed, max_episode_steps=s["episode_steps"])
    expert = make_expert(s["robot"], task, noise_std=0.0, seed=seed)
    agent = Agent(config, env.spec, seed=seed)
    pretrain_eval: list[bool] = []

    def after_pretrain() -> None:
        if not config.runtime.pretrain_updates:
            return
        for i in range(s["pretrain_eval"]):  # goals the demos never used
            episode = agent_episode(env, agent, "eval", EVAL_SEED_OFFSET + seed * 100 + i)
            pretrain_eval.append(episode.end.success)
        print(f"[ablation] {variant}/{task}/seed {seed}: eval success after pretraining "
              f"{np.mean(pretrain_eval):.2f}", file=sys.stderr, flush=True)

    start = time.monotonic()
    try:
        result = train_online(agent, env, expert, env_steps=s["env_steps"],
                              eval_every=s["eval_every"], seed=seed,
                              after_pretrain=after_pretrain)
    finally:
        env.close()
    evals = np.asarray(result.eval_success, float)
    first = None
    w = s["window"]
    for i in range(w, len(evals) + 1):
        if evals[i - w:i].mean() >= 0.8:
            first = int(i * s["eval_every"] * s["episode_steps"])  # about: full episodes
            break
    return {"variant": variant, "task": task, "seed": seed, "env_steps": result.env_steps,
            "updates": result.updates,
            "pretrain_eval": float(np.mean(pretrain_eval)) if pretrain_eval else None,
            "success_last_n": result.success_rate(s["last_n"]), "first_step_at_0.8": first,
            "wall_s": round(time.monotonic() - start, 1), "eval_success": result.eval_success,
            "agent": agent_name, "overrides": overrides, "recipe": recipe,
            "preset": s["preset"]}


def write_tables(s: dict[str, Any], cells: list[dict[str, Any]], out: Path) -> Path:
    with open(out / "table.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=FIELDS, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(cells)
    lines = [f"Ablation: recipe `{s['recipe']}` unless a row says otherwise, preset "
             f"`{s['preset']}`, {s['env_steps']:,} training env steps, seeds {s['seeds']}; "
             f"success over the last {s['last_n']} evaluation episodes (one every "
             f"{s['eval_every']} training episodes), the eval success right after pretraining, "
             f"and the first training step (about) at which {s['window']} evaluation episodes "
             f"in a row averaged 0.8.", "",
             "| variant | agent | recipe | overrides | task | seed | after pretraining | last "
             f"{s['last_n']} | first at 0.8 | updates | wall |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for c in cells:
        pre = "" if c["pretrain_eval"] is None else f"{c['pretrain_eval']:.2f}"
        first = "never" if c["first_step_at_0.8"] is None else f"{c['first_step_at_0.8']:,}"
        over = ", ".join(f"{k}={v}" for k, v in c["overrides"].items()) or "-"
        lines.append(f"| {c['variant']} | {c.get('agent', 'myoe')} | {c['recipe']} | {over} | "
                     f"{c['task']} | {c['seed']} | {pre} | {c['success_last_n']:.2f} | {first} | "
                     f"{c['updates']} | {c['wall_s'] / 60:.1f} min |")
    path = out / "table.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--config", required=True, help="ablation YAML (path or name in "
                        "myoe_lab/config)")
    parser.add_argument("--out", default="", help="output folder (default runs/ablation-<name>)")
    parser.add_argument("--dry-run", action="store_true", help="list the cells and stop")
    parser.add_argument("--variants", nargs="+", help="run only these variants")
    parser.add_argument("--tasks", nargs="+", help="run only these of the config's tasks")
    parser.add_argument("--seeds", nargs="+", type=int, help="run only these seeds")
    args = parser.parse_args(argv)
    try:
        s = load_settings(args.config)
    except (OSError, ValueError) as err:
        parser.error(str(err))
    out = Path(args.out or f"runs/ablation-{Path(args.config).stem}")
    out.mkdir(parents=True, exist_ok=True)
    unknown = sorted(set(args.variants or ()) - set(s["variants"]))
    if unknown:
        parser.error(f"unknown variants {unknown}; the config has {list(s['variants'])}")
    cells = [(v, t, seed) for t in s["tasks"] for seed in s["seeds"] for v in s["variants"]
             if (not args.variants or v in args.variants) and (not args.tasks or t in args.tasks)
             and (not args.seeds or seed in args.seeds)]
    done = {c: out / f"{c[0]}-{c[1]}-seed{c[2]}.json" for c in cells}
    todo = [c for c in cells if not done[c].exists()]
    print(f"[ablation] {len(cells)} cells, {len(cells) - len(todo)} done, {len(todo)} to run "
          f"in {out}", flush=True)
    if args.dry_run:
        for c in todo:
            print(f"  {c[0]} {c[1]} seed {c[2]}")
        return 0
    start = time.monotonic()
    for i, cell in enumerate(todo):
        result = run_cell(s, *cell)
        tmp = done[cell].with_suffix(".tmp")
        tmp.write_text(json.dumps(result, indent=1))
        tmp.replace(done[cell])  # a cell is either whole or absent
        rate = (time.monotonic() - start) / (i + 1)
        print(f"[ablation] {i + 1}/{len(todo)} {cell[0]} {cell[1]} seed {cell[2]}: last "
              f"{s['last_n']} {result['success_last_n']:.2f}, after pretraining "
              f"{result['pretrain_eval']}, ETA {rate * (len(todo) - i - 1) / 60:.0f} min",
              flush=True)
    order = list(s["variants"])
    results = sorted((json.loads(p.read_text()) for p in out.glob("*.json")),
                     key=lambda c: (c["task"], c["seed"], order.index(c["variant"])
                                    if c["variant"] in order else len(order), c["variant"]))
    print(f"[ablation] wrote {write_tables(s, results, out)}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
