"""The main job: MYOE learns Meta-World button-press-v3 from five demonstrations.

  ./myoe main                       # defaults below: ~20 minutes on 2 CPU cores
  ./myoe main --minutes 5 --preset tiny --run-dir runs/quick

It prepares the five expert episodes (the shipped bags, converted; or, without them, a seeded
scripted-expert run written through the same episode files), starts the learning graph (sim
bridge, actor, replay server, learner) as separate processes, interleaves evaluation rounds in
eval mode, prints the success rate as it goes, and at the end stops every node (each saves its
state), writes results.csv and learning_curve.png into the run directory, and prints a one-line
summary.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor

from myoe_agent.core.metrics_log import format_duration
from myoe_agent.nodes import qos
from myoe_agent.tools import episode_log, launch
from myoe_agent.tools.expert_demos import prepare_demos
from myoe_msgs.msg import EpisodeResult


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robot", default="metaworld")
    parser.add_argument("--task", default="button-press-v3")
    parser.add_argument("--agent", default="myoe", help="myoe, dreamer_bc, mbc, ...")
    parser.add_argument("--preset", default="cpu")
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--minutes", type=float, default=20.0, help="wall-clock budget")
    parser.add_argument("--episode-steps", type=int, default=150,
                        help="episode length (the expert succeeds within ~90 steps)")
    parser.add_argument("--eval-interval", type=int, default=5,
                        help="train episodes between evaluation rounds")
    parser.add_argument("--eval-episodes", type=int, default=5, help="episodes per round")
    parser.add_argument("--last-n", type=int, default=20,
                        help="headline: success over the last N eval episodes")
    parser.add_argument("--demos", type=int, default=5, help="expert episodes")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--run-dir", default=None, help="default: runs/<task>-<agent>-<time>")
    return parser.parse_args(argv)


def graph_config(args: argparse.Namespace, run_dir: Path, demo_dir: Path) -> dict:
    return {
        "run_dir": str(run_dir),
        "num_actors": 1,
        "agent": {"preset": args.preset, "agent": args.agent, "device": args.device,
                  "agent_seed": args.seed},
        "robot": {"package": "myoe_sim_bridge", "executable": "sim_bridge", "parameters": {
            "robot": args.robot, "task": args.task, "seed": args.seed,
            "max_episode_steps": args.episode_steps}},
        "actor": {"parameters": {"eval_interval": args.eval_interval,
                                 "eval_episodes": args.eval_episodes, "seed": args.seed}},
        "replay_server": {"parameters": {"demo_paths": [str(demo_dir)]}},
        "learner": {"parameters": {"log_every_s": 30.0}},
    }


class Progress:
    """Collects episode results and prints one line per finished evaluation round."""

    def __init__(self, round_size: int, last_n: int, budget_s: float) -> None:
        self.rows: list[episode_log.EpisodeRow] = []
        self.round_size, self.last_n, self.budget_s = round_size, last_n, budget_s
        self.start = time.monotonic()
        self._evals_in_round = 0

    def on_result(self, msg: EpisodeResult) -> None:
        elapsed = time.monotonic() - self.start
        self.rows.append(episode_log.EpisodeRow.from_msg(msg, elapsed))
        if msg.mode != "eval":
            return
        self._evals_in_round += 1
        if self._evals_in_round < self.round_size:
            return
        self._evals_in_round = 0
        rounds = episode_log.eval_rounds(self.rows, self.round_size)
        last, count = episode_log.last_n_success(self.rows, self.last_n)
        steps_per_s = msg.env_steps / max(elapsed, 1e-6)
        print(f"[main] eval round {len(rounds):>3} | success {rounds[-1][1]:.2f} | last "
              f"{count} eval: {last:.2f} | train episodes {msg.train_episodes} | env steps "
              f"{msg.env_steps} ({steps_per_s:.0f}/s) | policy v{msg.policy_version} | "
              f"{format_duration(elapsed)} elapsed, {format_duration(self.budget_s - elapsed)} "
              "left", flush=True)


def run(args: argparse.Namespace) -> int:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    run_dir = Path(args.run_dir or f"runs/{args.task}-{args.agent}-{stamp}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    print(f"[main] run directory: {run_dir}", flush=True)
    demo_dir = prepare_demos(args.robot, args.task, run_dir / "demos", count=args.demos,
                             seed=args.seed, max_episode_steps=args.episode_steps)
    graph = launch.Graph(graph_config(args, run_dir, demo_dir), log_dir=run_dir / "logs")
    budget_s = args.minutes * 60.0
    progress = Progress(args.eval_episodes, args.last_n, budget_s)

    context = Context()
    rclpy.init(context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    node = rclpy.create_node("main_job", context=context)
    node.create_subscription(EpisodeResult, "/a0/episode_result", progress.on_result, qos.STEPS)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    print(f"[main] {args.agent}/{args.preset} on {args.robot} {args.task}, budget "
          f"{args.minutes:g} min; node logs in {run_dir / 'logs'}", flush=True)
    graph.start()
    dead, interrupted = None, False
    try:
        while time.monotonic() - progress.start < budget_s:
            executor.spin_once(timeout_sec=0.2)
            dead = graph.poll_failure()
            if dead is not None:
                break
    except KeyboardInterrupt:
        interrupted = True
        print("[main] interrupted; stopping the graph (each node saves its state)", flush=True)
    codes = graph.stop()
    executor.spin_once(timeout_sec=0.1)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    return report(args, run_dir, progress, dead, codes, interrupted)


def report(args, run_dir: Path, progress: Progress, dead, codes, interrupted: bool) -> int:
    rows = progress.rows
    episode_log.write_csv(rows, run_dir / "results.csv")
    png = episode_log.plot_learning_curve(
        rows, args.eval_episodes, run_dir / "learning_curve.png",
        f"{args.agent} on {args.task} ({args.preset})")
    last, count = episode_log.last_n_success(rows, args.last_n)
    elapsed = time.monotonic() - progress.start
    steps = max((r.env_steps for r in rows), default=0)
    train = sum(r.mode == "train" for r in rows)
    if dead is not None:
        log = dead.log_path or "its output above"
        print(f"[main] node {dead.name} died with exit code {dead.process.returncode}; see {log}",
              file=sys.stderr, flush=True)
    print(f"[main] wrote {run_dir / 'results.csv'} and {png}", flush=True)
    print(f"[main] SUMMARY {args.task} | {args.agent}/{args.preset} | "
          f"{format_duration(elapsed)} | {steps} env steps, {train} train episodes | "
          f"eval success over the last {count}: {last:.2f} (target 0.80)", flush=True)
    failed = dead is not None or any(c not in (0, -2) for c in codes.values())
    return 1 if failed and not interrupted else 0


def main(argv: list[str] | None = None) -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    return run(parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
