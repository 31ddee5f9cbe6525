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
import json
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from importlib import metadata
from pathlib import Path

import rclpy
from myoe_msgs.msg import EpisodeResult
from myoe_msgs.srv import Stats
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

from myoe_agent.core.metrics_log import format_duration
from myoe_agent.core.presets import DEFAULT_RECIPE
from myoe_agent.tools import launch
from myoe_lab import episode_log
from myoe_lab.expert_demos import prepare_demos
from myoe_lab.run_facts import RunningCells, config_precision, machine_facts
from myoe_robot_interface import qos
from myoe_robot_interface.ros_domain import claim_domain_id

VERSIONED = ("torch", "numpy", "mujoco", "metaworld", "robosuite", "gymnasium-robotics",
             "ros-jazzy-rclpy", "safetensors", "rosbags")
RUNNERS = ("graph", "in_process")  # in_process: myoe_lab.in_process_run


@dataclasses.dataclass
class Protocol:
    robot: str = "metaworld"
    task: str = "button-press-v3"
    agent: str = "myoe"
    preset: str = "cpu"
    recipe: str = DEFAULT_RECIPE  # how the agent starts from its demos (presets.RECIPES)
    device: str = "cpu"
    seed: int = 0
    env_steps: int = 0           # training env-step budget (0: none)
    minutes: float = 0.0         # wall-clock budget (0: none)
    episode_steps: int = 150     # episode length
    cameras: tuple[str, ...] = ()
    eval_interval: int = 5       # train episodes between evaluation rounds
    eval_episodes: int = 5       # episodes per round
    last_n: int = 100            # headline: success over the last N eval episodes
    demos: int = 5
    demo_noise: float = 0.0      # std of the noise on the experts' actions (imperfect demos)
    run_dir: str = ""
    config_overrides: str = "{}"  # JSON, given to actor and learner alike
    num_envs: int = 1            # environments the sim bridge steps at once (batched actor)
    runner: str = "graph"        # graph (the ROS nodes) or in_process (their parts, one process)
    # in_process: keep the final learner checkpoint (agent.safetensors) and the replay
    # (replay/) in the run directory, for the regret probe (myoe_lab.regret_probe)
    keep_model: bool = False

    def __post_init__(self) -> None:
        if self.env_steps <= 0 and self.minutes <= 0:
            raise ValueError("give a budget: env_steps > 0 and/or minutes > 0")
        if self.eval_interval < 1 or self.eval_episodes < 1:
            raise ValueError("eval_interval and eval_episodes must be at least 1")
        if self.num_envs < 1:
            raise ValueError("num_envs must be at least 1")
        if self.runner not in RUNNERS:
            raise ValueError(f"runner must be one of {', '.join(RUNNERS)}, got {self.runner!r}")
        if self.runner == "in_process" and self.num_envs != 1:
            raise ValueError("the in_process runner steps one environment (num_envs 1)")
        if self.keep_model and self.runner != "in_process":
            raise ValueError("keep_model is for the in_process runner (a graph run keeps its "
                             "learner checkpoints and replay in its run directory anyway)")


def graph_config(p: Protocol, run_dir: Path, demo_dir: Path) -> dict:
    robot = {"robot": p.robot, "task": p.task, "seed": p.seed,
             "max_episode_steps": p.episode_steps}
    if p.cameras:
        robot["cameras"] = list(p.cameras)
    return {
        "run_dir": str(run_dir), "num_actors": 1, "num_envs": p.num_envs,
        "agent": {"preset": p.preset, "agent": p.agent, "recipe": p.recipe, "device": p.device,
                  "agent_seed": p.seed, "config_overrides": p.config_overrides},
        "robot": {"package": "myoe_sim_bridge", "executable": "sim_bridge",
                  "parameters": robot},
        "actor": {"parameters": {"eval_interval": p.eval_interval,
                                 "eval_episodes": p.eval_episodes, "seed": p.seed}},
        "replay_server": {"parameters": {"demo_paths": [str(demo_dir)], "seed": p.seed}},
        "learner": {"parameters": {"log_every_s": 30.0}},
    }


class Progress:
    """Collects episode results; prints one line per finished evaluation round."""

    def __init__(self, p: Protocol) -> None:
        self.p = p
        self.rows: list[episode_log.EpisodeRow] = []
        self.start = time.monotonic()
        self.train_steps = 0
        self.eval_steps = 0
        self._evals_in_round = 0
        self.on_round: Callable[[], object] | None = None  # after each eval round's line

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def on_result(self, msg: EpisodeResult) -> None:
        if msg.mode == "train":
            self.train_steps += msg.length
        else:
            self.eval_steps += msg.length
        self.rows.append(episode_log.EpisodeRow.from_msg(msg, self.elapsed, self.train_steps,
                                                         self.eval_steps))
        if msg.mode == "train":
            return
        self._evals_in_round += 1
        if self._evals_in_round == self.p.eval_episodes:
            self._evals_in_round = 0
            self.print_round(msg)
            if self.on_round is not None:
                self.on_round()

    def print_round(self, msg: EpisodeResult) -> None:
        rounds = episode_log.eval_rounds(self.rows, self.p.eval_episodes)
        last, count = episode_log.last_n_success(self.rows, self.p.last_n)
        print(f"[eval] round {len(rounds):>3} | success {rounds[-1][1]:.2f} | last {count} "
              f"eval: {last:.2f} | train episodes {msg.train_episodes}, train steps "
              f"{self.train_steps} | policy v{msg.policy_version} | "
              f"{format_duration(self.elapsed)} elapsed{self.eta()}", flush=True)

    def eta(self) -> str:
        left = []
        if self.p.minutes:
            left.append(self.p.minutes * 60 - self.elapsed)
        if self.p.env_steps and self.train_steps:
            left.append(self.elapsed * (self.p.env_steps / self.train_steps - 1))
        return f", ETA {format_duration(min(left))}" if left else ""

    def budget_spent(self) -> bool:
        return bool((self.p.minutes and self.elapsed >= self.p.minutes * 60) or
                    (self.p.env_steps and self.train_steps >= self.p.env_steps))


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
                             cameras=p.cameras)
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
    previous = _interrupt_on_signals()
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


def ratio_summary(replay: dict[str, float], actor: dict[str, float],
                  train_env_steps: int) -> dict[str, float | None]:
    """The train ratio the run achieved against the configured one, from the replay server's
    counters: updates (main batches) per training env step, and how long the actor was held."""
    samples, sampled = replay.get("samples", 0.0), replay.get("sampled_steps", 0.0)
    configured = replay.get("samples_per_insert")
    achieved = samples / train_env_steps if train_env_steps and replay else None
    per_update = sampled / samples if samples else None
    return {
        "updates_per_env_step": None if achieved is None else round(achieved, 5),
        "configured_updates_per_env_step":
            round(configured / per_update, 5) if configured and per_update else None,
        "replayed_steps_per_env_step":
            round(sampled / train_env_steps, 3) if train_env_steps and replay else None,
        "samples_per_insert": configured,
        "actor_held_s": actor.get("held_s"),
    }


def format_ratio(summary: dict) -> str:
    """'0.0312 updates per env step (configured 0.0312)', or why it is not known."""
    achieved = summary.get("updates_per_env_step")
    configured = summary.get("configured_updates_per_env_step")
    if achieved is None:
        return "updates per env step unknown (the replay server did not answer)"
    text = f"{achieved:.4f} updates per env step"
    if configured:
        text += f" (configured {configured:.4f}, {achieved / configured:.0%})"
    return text


def _interrupt_on_signals() -> dict:
    """Ctrl-C and SIGTERM end the run the same way (nodes stop and save, results are written),
    also when started in the background, where SIGINT arrives ignored (and the nodes would
    inherit that). Returns the handlers it replaced."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def interrupt(_signum, _frame):
        raise KeyboardInterrupt

    previous = {}
    for signum in (signal.SIGINT, signal.SIGTERM):
        previous[signum] = signal.getsignal(signum)
        signal.signal(signum, interrupt)
    return previous


def write_results(p: Protocol, run_dir: Path, progress: Progress, dead, codes,
                  interrupted: bool, node_stats: dict | None = None,
                  extra: dict | None = None) -> dict:
    """results.csv and run.json; `extra` adds to (or replaces) run.json's figures."""
    episode_log.write_csv(progress.rows, run_dir / "results.csv")
    last, count = episode_log.last_n_success(progress.rows, p.last_n)
    first, first_count = episode_log.first_n_success(progress.rows, p.last_n)
    summary = {
        "protocol": dataclasses.asdict(p), "versions": versions(), "git": git_commit(),
        "success_last_n": last, "last_n_episodes": count,
        # the start (the first N eval episodes, right after pretraining): last minus first is
        # what the run learned online
        "success_first_n": first, "first_n_episodes": first_count,
        "train_env_steps": progress.train_steps, "eval_env_steps": progress.eval_steps,
        "train_episodes": sum(r.mode == "train" for r in progress.rows),
        "eval_episodes": sum(r.mode == "eval" for r in progress.rows),
        "wall_s": round(progress.elapsed, 1), "exit_codes": codes,
        "failed_node": dead.name if dead is not None else None, "interrupted": interrupted,
        **ratio_summary((node_stats or {}).get("replay", {}), (node_stats or {}).get("actor", {}),
                        progress.train_steps),
        **(extra or {}),
    }
    (run_dir / "run.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if dead is not None:
        print(f"[eval] node {dead.name} died with exit code {dead.process.returncode}; see "
              f"{dead.log_path}", file=sys.stderr, flush=True)
    return summary


def versions() -> dict[str, str]:
    out = {}
    for name in VERSIONED:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "not installed"
    out["python"] = sys.version.split()[0]
    return out


def git_commit() -> str:
    root = os.environ.get("MYOE_ROOT", ".")
    try:
        commit = subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True,
                                text=True, timeout=10, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", root, "status", "--porcelain",
                                "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return commit + ("-dirty" if dirty else "")


def add_arguments(parser: argparse.ArgumentParser, defaults: Protocol) -> None:
    for f in dataclasses.fields(Protocol):
        flag = "--" + f.name.replace("_", "-")
        value = getattr(defaults, f.name)
        if isinstance(value, tuple):
            parser.add_argument(flag, nargs="*", default=list(value))
        elif isinstance(value, bool):
            parser.add_argument(flag, type=parse_bool, default=value, metavar="{true,false}")
        else:
            parser.add_argument(flag, type=type(value), default=value)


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
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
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
          f"{summary['last_n_episodes']} eval episodes {summary['success_last_n']:.2f}; "
          f"{format_ratio(summary)}", flush=True)
    return 1 if summary["failed_node"] else 0


if __name__ == "__main__":
    sys.exit(main())
