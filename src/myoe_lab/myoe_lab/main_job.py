"""The main job: MYOE learns Meta-World button-press-v3 from five demonstrations.

  ./myoe main                       # the defaults: ~20 minutes on 2 CPU cores
  ./myoe main --minutes 5 --preset tiny --run-dir runs/quick

The evaluation protocol (myoe_lab/evaluate.py) with a wall-clock budget: it prepares the five
expert episodes, starts the learning graph (sim bridge, actor, replay server, learner) as
separate processes, runs an evaluation round of deterministic episodes after every few training
episodes and prints the success rate as it goes. At the end every node is stopped (each saves
its state), results.csv, run.json and learning_curve.png land in the run directory, and one
summary line is printed. The headline is the success rate over the last 20 eval episodes.
"""

from __future__ import annotations

import argparse
import os
import sys

from myoe_agent.core.metrics_log import format_duration
from myoe_lab import episode_log, evaluate

MAIN_DEFAULTS = evaluate.Protocol(minutes=20.0, last_n=20, episode_steps=150,
                                  eval_interval=5, eval_episodes=5)


def main(argv: list[str] | None = None) -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    evaluate.add_arguments(parser, MAIN_DEFAULTS)
    try:
        protocol = evaluate.protocol_from_args(parser.parse_args(argv))
    except ValueError as err:
        parser.error(str(err))
    run_dir, summary = evaluate.run(protocol)
    rows = episode_log.read_csv(run_dir / "results.csv")
    png = episode_log.plot_learning_curve(
        rows, protocol.eval_episodes, run_dir / "learning_curve.png",
        f"{protocol.agent} on {protocol.task} ({protocol.preset})")
    print(f"[main] wrote {run_dir / 'results.csv'}, run.json and {png}", flush=True)
    print(f"[main] SUMMARY {protocol.task} | {protocol.agent}/{protocol.preset} | "
          f"{format_duration(summary['wall_s'])} | {summary['train_env_steps']} train env steps, "
          f"{summary['train_episodes']} train episodes | eval success over the last "
          f"{summary['last_n_episodes']}: {summary['success_last_n']:.2f} (target 0.80) | "
          f"{evaluate.format_ratio(summary)}", flush=True)
    return 1 if summary["failed_node"] and not summary["interrupted"] else 0


if __name__ == "__main__":
    sys.exit(main())
