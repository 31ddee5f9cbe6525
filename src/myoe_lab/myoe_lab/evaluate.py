"""The evaluation protocol of the paper, through the ROS graph.

  ./myoe run myoe_lab evaluate --task drawer-close-v3 --agent dreamer_bc --seed 1 \
      --env-steps 30000 --run-dir runs/sweep/drawer-close-v3/dreamer_bc/seed1

For one task, agent and seed: prepare the expert episodes, train through the learning graph
(sim bridge, actor, replay server, learner as processes) until the budget (training env steps
and/or wall-clock minutes) is spent, with an evaluation round of deterministic episodes after
every `eval_interval` training episodes. Every episode's success and return go to results.csv;
run.json holds the config, package versions and the git commit, and the headline figure:
the success rate over the last N evaluation (non-learning) episodes (N = 100 as in the paper,
20 for the real-robot setting).
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import signal
import sys
import textwrap
import time
from pathlib import Path

import rclpy
from myoe_msgs.msg import EpisodeResult
from myoe_msgs.srv import Stats
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from myoe_agent.tools import launch
from myoe_lab import real_arm
from myoe_lab.expert_demos import prepare_demos
from myoe_lab.protocol import DRIVEN_ROBOTS, Protocol
from myoe_lab.run_facts import RunningCells, config_precision, machine_facts
from myoe_lab.run_record import Progress, format_ratio, interrupt_on_signals, write_results
from myoe_robot_interface import qos
from myoe_robot_interface.ros_domain import claim_domain_id


def graph_config(p: Protocol, run_dir: Path, demo_dir: Path) -> dict:
    robot = {"robot": p.robot, "task": p.task, "seed": p.seed,
             "max_episode_steps": p.episode_steps}
    if p.cameras:
        robot["cameras"] = list(p.cameras)
    node = {"package": "myoe_sim_bridge", "executable": "sim_bridge", "parameters": robot}
    if p.robot in DRIVEN_ROBOTS:  # a driver on its emulated arm, as its bringup runs it
        node = real_arm.robot_node(p.robot, p.task, p.seed, p.episode_steps)
    actor = {**p.actor_eval_settings(), "seed": p.seed}
    if p.episodes and not p.eval_interval:  # the arm stops after exactly the budget
        actor["max_episodes"] = p.episodes
    return {
        "run_dir": str(run_dir), "num_actors": 1, "num_envs": p.num_envs,
        "agent": {"preset": p.preset, "agent": p.agent, "recipe": p.recipe, "device": p.device,
                  "agent_seed": p.seed, "config_overrides": p.config_overrides},
        "robot": node,
        "actor": {"parameters": actor},
        "replay_server": {"parameters": {"demo_paths": [str(demo_dir)], "seed": p.seed}},
        "learner": {"parameters": {"log_every_s": 30.0}},
    }


def run(p: Protocol) -> tuple[Path, dict]:
    """Run the protocol; returns the run directory and the summary written to run.json.
    Exits (SystemExit, with the names) when the ROS domain has nodes of another process."""
    run_dir = Path(p.run_dir or f"runs/{p.task}-{p.agent}-seed{p.seed}-"
                   f"{time.strftime('%Y%m%d-%H%M%S')}").resolve()
    run_dir.mkdir(parents=True, exist_ok=True)
    domain = claim_domain_id()  # another graph on this machine must not hear this one
    print(f"[eval] {p.agent}/{p.preset} ({p.recipe}) on {p.robot} {p.task}, seed {p.seed}; "
          f"run directory {run_dir}; ROS_DOMAIN_ID={domain}", flush=True)
    demo_dir = prepare_demos(p.robot, p.task, run_dir / "demos", count=p.demos, seed=p.seed,
                             max_episode_steps=p.episode_steps, noise_std=p.demo_noise,
                             cameras=p.cameras, shaking=p.demo_shaking)
    graph = launch.Graph(graph_config(p, run_dir, demo_dir), log_dir=run_dir / "logs")
    progress = Progress(p)
    cells = RunningCells().__enter__()  # left once the graph has stopped
    progress.on_round = cells.sample
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("evaluate", context=context)
    node.create_subscription(EpisodeResult, "/a0/episode_result", progress.on_result, qos.STEPS)
    stats_clients = {"replay": node.create_client(Stats, "/replay/stats"),
                     "actor": node.create_client(Stats, "/a0/actor/stats")}
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    previous = interrupt_on_signals()
    try:
        graph.start()  # this process's own node above is not counted as foreign
    except launch.ForeignNodesError as err:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        cells.__exit__(None, None, None)
        raise SystemExit(f"evaluate: {err}") from None  # a message and exit code 1 (main_job too)
    dead, interrupted = None, False
    try:
        while not progress.budget_spent():
            executor.spin_once(timeout_sec=0.2)
            dead = graph.poll_failure()
            if dead is not None:
                break
    except KeyboardInterrupt:
        interrupted = True
        print("[eval] interrupted; stopping the graph (each node saves its state)", flush=True)
    try:
        node_stats = {name: ask_stats(executor, client) for name, client in stats_clients.items()}
    except KeyboardInterrupt:  # a second Ctrl-C: the graph must still be stopped cleanly
        node_stats, interrupted = {}, True
    codes = graph.stop()
    for signum, handler in previous.items():
        signal.signal(signum, handler)
    node.destroy_node()
    rclpy.try_shutdown(context=context)
    cells.__exit__(None, None, None)
    # the nodes' torch threads: the agent parameter torch_threads, 1 unless the grid says
    facts = machine_facts(config_precision(p.preset, p.agent, p.recipe, p.config_overrides,
                                           p.device), 1, cells.peak)
    summary = write_results(p, run_dir, progress, dead, codes, interrupted, node_stats, facts)
    return run_dir, summary


def ask_stats(executor, client, timeout_s: float = 5.0) -> dict[str, float]:
    """A node's Stats answer as a dict; {} when it does not answer in time."""
    if not client.service_is_ready():
        return {}
    future = client.call_async(Stats.Request())
    end = time.monotonic() + timeout_s
    while not future.done() and time.monotonic() < end:
        executor.spin_once(timeout_sec=0.1)
    if not future.done() or future.result() is None:
        client.remove_pending_request(future)
        return {}
    return dict(zip(future.result().keys, future.result().values))


class HelpFormatter(argparse.RawDescriptionHelpFormatter):
    """Keeps the description's lines and does not break a name such as handle-pull-v3 at
    its hyphens when it wraps an option's help."""

    def _split_lines(self, text: str, width: int) -> list[str]:
        return textwrap.wrap(" ".join(text.split()), width, break_on_hyphens=False)


def add_arguments(parser: argparse.ArgumentParser, defaults: Protocol,
                  helps: dict[str, str] | None = None) -> None:
    """One option per Protocol field, its help the field's doc (or helps[name]) and its
    default from `defaults`."""
    for f in dataclasses.fields(Protocol):
        flag = "--" + f.name.replace("_", "-")
        value = getattr(defaults, f.name)
        shown = ("none" if value == () else "empty" if value == "" else
                 str(value).lower() if isinstance(value, bool) else "%(default)s")
        text = f"{(helps or {}).get(f.name, f.metadata['doc'])} (default: {shown})"
        if isinstance(value, tuple):
            parser.add_argument(flag, nargs="*", default=list(value), help=text)
        elif isinstance(value, bool):
            parser.add_argument(flag, type=parse_bool, default=value, metavar="{true,false}",
                                help=text)
        else:
            parser.add_argument(flag, type=type(value), default=value, help=text)


def parse_bool(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("true", "1", "yes"):
        return True
    if lowered in ("false", "0", "no"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def protocol_from_args(args: argparse.Namespace) -> Protocol:
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(Protocol)}
    values["cameras"] = tuple(values["cameras"])
    return Protocol(**values)


def main(argv: list[str] | None = None) -> int:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                     formatter_class=HelpFormatter)
    add_arguments(parser, Protocol(env_steps=30_000))
    try:
        protocol = protocol_from_args(parser.parse_args(argv))
    except ValueError as err:
        parser.error(str(err))
    if protocol.runner == "in_process":
        from myoe_lab import in_process_run
        _, summary = in_process_run.run(protocol)
    else:
        _, summary = run(protocol)
    print(f"[eval] {protocol.task} {protocol.agent} seed {protocol.seed}: success over the last "
          f"{summary['last_n_episodes']} {summary['headline_mode']} episodes "
          f"{summary['success_last_n']:.2f}; "
          f"{format_ratio(summary)}", flush=True)
    return 1 if summary["failed_node"] else 0


if __name__ == "__main__":
    sys.exit(main())
