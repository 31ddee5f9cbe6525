"""What a run records, whichever runner ran it (the graph's evaluate.run or
in_process_run.run): the episode results as they come (Progress, with the round lines), and
results.csv and run.json at the end (write_results: the headline success, the train ratio
achieved, the versions and the git commit). Also the signal handling both runners share.
Its own module so that neither runner imports the other.
"""

from __future__ import annotations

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
from typing import TYPE_CHECKING

from myoe_agent.core.runtime.metrics_log import format_duration
from myoe_lab import episode_log
from myoe_lab.protocol import Protocol

if TYPE_CHECKING:
    from myoe_msgs.msg import EpisodeResult

VERSIONED = ("torch", "numpy", "mujoco", "metaworld", "robosuite", "gymnasium-robotics",
             "ros-jazzy-rclpy", "safetensors", "rosbags")


class Progress:
    """Collects episode results; prints one line per finished evaluation round."""

    def __init__(self, p: Protocol) -> None:
        self.p = p
        self.rows: list[episode_log.EpisodeRow] = []
        self.start = time.monotonic()
        self.train_steps = 0
        self.train_episodes = 0
        self.eval_steps = 0
        self._evals_in_round = 0
        self.on_round: Callable[[], object] | None = None  # after each eval round's line

    @property
    def elapsed(self) -> float:
        return time.monotonic() - self.start

    def on_result(self, msg: EpisodeResult) -> None:
        if msg.mode == "train":
            self.train_steps += msg.length
            self.train_episodes += 1
        else:
            self.eval_steps += msg.length
        self.rows.append(episode_log.EpisodeRow.from_msg(msg, self.elapsed, self.train_steps,
                                                         self.eval_steps))
        if msg.mode == "train":
            if self.p.eval_interval == 0:
                self.print_train(msg)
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

    def print_train(self, msg: EpisodeResult) -> None:
        """Without evaluation rounds: a line per training episode (a real arm's are few)."""
        last, count = episode_log.last_n_success(self.rows, self.p.last_n, "train")
        print(f"[train] episode {self.train_episodes:>4} | success {bool(msg.success)!s:<5} | "
              f"return {msg.episode_return:7.2f} | last {count}: {last:.2f} | train steps "
              f"{self.train_steps} | policy v{msg.policy_version} | "
              f"{format_duration(self.elapsed)} elapsed{self.eta()}", flush=True)

    def eta(self) -> str:
        left = []
        if self.p.minutes:
            left.append(self.p.minutes * 60 - self.elapsed)
        if self.p.env_steps and self.train_steps:
            left.append(self.elapsed * (self.p.env_steps / self.train_steps - 1))
        if self.p.episodes and self.train_episodes:
            left.append(self.elapsed * (self.p.episodes / self.train_episodes - 1))
        return f", ETA {format_duration(min(left))}" if left else ""

    def budget_spent(self) -> bool:
        return bool((self.p.minutes and self.elapsed >= self.p.minutes * 60) or
                    (self.p.env_steps and self.train_steps >= self.p.env_steps) or
                    (self.p.episodes and self.train_episodes >= self.p.episodes))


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


def interrupt_on_signals() -> dict:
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
    mode = p.headline_mode  # eval episodes, or the training ones where there are no rounds
    last, count = episode_log.last_n_success(progress.rows, p.last_n, mode)
    first, first_count = episode_log.first_n_success(progress.rows, p.last_n, mode)
    summary = {
        "protocol": dataclasses.asdict(p), "versions": versions(), "git": git_commit(),
        "headline_mode": mode, "success_last_n": last, "last_n_episodes": count,
        "return_last_n": episode_log.last_n_return(progress.rows, p.last_n, mode),
        # the start (the first N eval episodes, right after pretraining): last minus first is
        # what the run learned online
        "success_first_n": first, "first_n_episodes": first_count,
        "train_env_steps": progress.train_steps, "eval_env_steps": progress.eval_steps,
        "train_episodes": progress.train_episodes,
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
