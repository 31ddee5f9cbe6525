"""The main job: MYOE learns Meta-World handle-pull-v3 from five demonstrations.

  ./myoe main                       # the defaults: ~20 minutes on 2 CPU cores
  ./myoe main --task button-press-v3 --minutes 5
  ./myoe main --minutes 5 --preset tiny --run-dir runs/quick
  ./myoe main --task px100-block-picking     # the real-arm cells (~30 min each, real time)
  ./myoe main --task sevenbot-reach

handle-pull-v3 is a task that behaviour cloning of the five demos does not solve (its BC floor,
docs/bc_floor.md, is 0.47), so the job shows what MYOE is for. Its task settings (TASK_SETTINGS)
are those of the best in-process ablation cells there (docs/results.md): 1,200 pretraining
updates (most of the gain), two-hot value and reward heads with the replay value loss, the
preference prior on its own core (level with the shared one over three cells).
Any other task runs with the agent's defaults; --config-overrides replaces the task settings.

px100-block-picking and sevenbot-reach run the MYOE cell of the paper's real-arm experiment
(myoe_lab/real_arm.py; the grids config/sweep_real_arm_*.yaml): the arm's driver on its emulated
device at 1 Hz, 5 demos of 10 steps with 0.15 rad of shaking, 125 training episodes and no
evaluation rounds, the headline over the last 20 training episodes, printed beside the
baselines' figures of docs/results/real-arm/summary.csv. Options given still override these.

The evaluation protocol (myoe_lab/evaluate.py) with a wall-clock budget: it prepares the five
expert episodes, starts the learning graph (sim bridge, actor, replay server, learner) as
separate processes, runs an evaluation round of deterministic episodes after every few training
episodes and prints the success rate as it goes. At the end every node is stopped (each saves
its state), results.csv, run.json and learning_curve.png land in the run directory, and one
summary line is printed. The headline is the success rate over the last 20 eval episodes,
printed beside that of the first 20 (the policy right after pretraining on the demos): their
difference, not the distance to the BC floor, is what the agent learned online.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import json
import os
import sys
from pathlib import Path

from myoe_agent.core.runtime.metrics_log import format_duration
from myoe_lab import episode_log, evaluate, real_arm, real_arm_table
from myoe_lab.report import bc_floor_cells
from myoe_lab.sweep_grid import task_label

MAIN_TASK = "handle-pull-v3"
# what the main job runs a task with unless --config-overrides says otherwise (issue 13)
TASK_SETTINGS = {
    "handle-pull-v3": {"runtime.pretrain_updates": 1200, "heads.value_loss": "twohot",
                       "heads.reward_loss": "twohot", "behaviour.repval_scale": 0.3,
                       "ssm.preference_core": "separate"},
}
MAIN_DEFAULTS = evaluate.Protocol(task=MAIN_TASK, minutes=20.0, last_n=20, episode_steps=150,
                                  eval_interval=5, eval_episodes=5, config_overrides="")
BC_FLOOR_CSV = "docs/bc_floor.csv"  # the bc_floor tool's table, from the repository root
REAL_ARM_CSV = "docs/results/real-arm/summary.csv"  # real_arm_table's, from the repository root
# the real-arm experiment's protocol (config/sweep_real_arm_*.yaml) for its two task names
REAL_ARM = {"minutes": 0.0, "episodes": 125, "eval_interval": 0, "last_n": 20,
            "episode_steps": 10, "demos": 5, "demo_shaking": 0.15}


def defaults_for(task: str) -> evaluate.Protocol:
    """The main job's defaults for `task`: a real-arm task's experiment protocol, else
    MAIN_DEFAULTS with that task."""
    if task in real_arm.TASKS:
        robot, name = real_arm.TASKS[task]
        return dataclasses.replace(MAIN_DEFAULTS, robot=robot, task=name, **REAL_ARM)
    return dataclasses.replace(MAIN_DEFAULTS, task=task)


def baselines(robot_task: str, path: str = REAL_ARM_CSV) -> str:
    """The real-arm baselines' success over the last 20 episodes (mean over seeds) of
    `robot_task` (the protocol's task), or why there are none."""
    if not Path(path).is_file():
        return f"not measured yet ({path}; ./myoe run myoe_lab real_arm_table makes it)"
    with open(path, newline="") as f:
        rows = [r for r in csv.DictReader(f) if r["task"] == robot_task and r["agent"] != "myoe"]
    by: dict[str, list[float]] = {}
    for r in rows:
        by.setdefault(r["agent"], []).append(float(r["success_last20"]))
    if not by:
        return "not measured for this task"
    return ", ".join(f"{a} {sum(v) / len(v):.2f} ({len(v)} seeds)" for a, v in by.items())


def with_task_settings(args: argparse.Namespace) -> argparse.Namespace:
    """The task's settings where --config-overrides was not given (its default is empty)."""
    if not args.config_overrides:
        args.config_overrides = json.dumps(TASK_SETTINGS.get(args.task, {}))
    return args


def bc_floor(task: str, noise: float, path: str = BC_FLOOR_CSV) -> str:
    """The task's BC floor as "mean ± std", or a hint where the table is not found."""
    if not Path(path).is_file():
        return f"not found ({path}; ./myoe run myoe_lab bc_floor makes it)"
    return bc_floor_cells(path).get(task_label(task, noise), "not measured for this task")


def summary_line(protocol: evaluate.Protocol, summary: dict) -> str:
    """The job's last line: budget, steps, the success of the first and the last eval
    episodes, the BC floor (a real arm: the baselines) and the update ratio."""
    if protocol.robot in real_arm.TASKS_ROBOTS:
        return (f"[main] SUMMARY {protocol.robot} {protocol.task} | {protocol.agent}/"
                f"{protocol.preset} | {format_duration(summary['wall_s'])} | "
                f"{summary['train_episodes']} train episodes, {summary['train_env_steps']} "
                f"steps | success over the last {summary['last_n_episodes']} training "
                f"episodes: {summary['success_last_n']:.2f}, return "
                f"{summary['return_last_n']:.2f} (baselines: "
                f"{baselines(protocol.task)}) | {evaluate.format_ratio(summary)}")
    return (f"[main] SUMMARY {protocol.task} | {protocol.agent}/{protocol.preset} | "
            f"{format_duration(summary['wall_s'])} | {summary['train_env_steps']} train env "
            f"steps, {summary['train_episodes']} train episodes | eval success over the first "
            f"{summary['first_n_episodes']} (the pretrained start): "
            f"{summary['success_first_n']:.2f}, over the last {summary['last_n_episodes']}: "
            f"{summary['success_last_n']:.2f} (target 0.80; BC floor "
            f"{bc_floor(protocol.task, protocol.demo_noise)}) | "
            f"{evaluate.format_ratio(summary)}")


def make_parser(defaults: evaluate.Protocol = MAIN_DEFAULTS) -> argparse.ArgumentParser:
    """`./myoe main`'s options: the protocol's, with the main job's defaults (`defaults`)."""
    parser = argparse.ArgumentParser(
        prog="./myoe main", description=__doc__.split("\n\n")[0],
        epilog="examples:\n" + __doc__.split("\n\n")[1],
        formatter_class=evaluate.HelpFormatter)
    evaluate.add_arguments(parser, defaults, helps={
        "task": f"the simulator's task; {MAIN_TASK} runs with the settings of its best "
                f"ablation cells (docs/results.md), any other with the agent's defaults; "
                f"{' and '.join(real_arm.TASKS)}: the real-arm experiment's MYOE cell",
        "config_overrides": "JSON object of agent config overrides, given to actor and "
                            "learner alike, e.g. '{\"runtime.pretrain_updates\": 300}' "
                            "(empty: the task's settings; given, they replace them)"})
    return parser


def protocol_from_argv(argv: list[str] | None) -> evaluate.Protocol:
    """The protocol of a command line, its defaults those of its --task (defaults_for)."""
    task = make_parser().parse_known_args(argv)[0].task
    parser = make_parser(defaults_for(task))
    try:
        args = parser.parse_args(argv)
        if task in real_arm.TASKS:  # the robot's own name for it
            args.task = real_arm.TASKS[task][1]
        return evaluate.protocol_from_args(with_task_settings(args))
    except ValueError as err:
        parser.error(str(err))


def main(argv: list[str] | None = None) -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    protocol = protocol_from_argv(argv)
    run_dir, summary = evaluate.run(protocol)
    rows = episode_log.read_csv(run_dir / "results.csv")
    if protocol.robot in real_arm.TASKS_ROBOTS:  # no rounds: the training episodes' curve
        png = real_arm_table.plot({protocol.task: {protocol.agent: [
            real_arm_table.moving_success(rows)]}}, run_dir / "learning_curve.png")
    else:
        png = episode_log.plot_learning_curve(
            rows, protocol.eval_episodes, run_dir / "learning_curve.png",
            f"{protocol.agent} on {protocol.task} ({protocol.preset})")
    print(f"[main] wrote {run_dir / 'results.csv'}, run.json and {png}", flush=True)
    print(summary_line(protocol, summary), flush=True)
    return 1 if summary["failed_node"] and not summary["interrupted"] else 0


if __name__ == "__main__":
    sys.exit(main())
