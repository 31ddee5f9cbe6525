"""A small in-process online training loop: demos, acting, labelling, replay, updates, evaluation.

For core tests, benchmarks and the ablation tool (the product runs the same steps as ROS nodes
with the replay server). It runs the learner's own loop (core.loops.learner_loop.LearnerLoop) over
the replay server's own store (core.replay.ReplayService) in this process, in a temporary directory
(core.loops.in_process): every episode goes to the main table, successful and expert ones also to
the positive table, batches are fixed-length sequences within episodes as the replay server samples
them, and each train step is one update on a main batch with its demo sequences (plus one on a
positive batch when the config asks for it). The loop keeps the updates per env step of the
config's train ratio exactly (LearnerLoop.owe / train_owed), whatever the machine's speed. Its
episodes are the actor's (core.loops.local_runner: the ActorLoop the actor node runs, with its eval
schedule).
"""

from __future__ import annotations

import dataclasses
import sys
import tempfile
import time
from collections.abc import Callable

import numpy as np

from myoe_agent.core.loops.actor_loop import ActorSettings
from myoe_agent.core.loops.in_process import (
    in_process_learner,
    in_process_replay,
    insert_episode,
    replay_sink,
)
from myoe_agent.core.loops.local_runner import LocalRunner, expert_episode
from myoe_agent.core.runtime.agent import Agent
from myoe_robot_interface.env_api import Expert, SimEnv


@dataclasses.dataclass
class LoopResult:
    eval_success: list[bool]
    train_success: list[bool]
    updates: int
    env_steps: int
    seconds: float
    last_metrics: dict[str, float]

    def success_rate(self, last: int = 20) -> float:
        tail = self.eval_success[-last:]
        return float(np.mean(tail)) if tail else 0.0


def train_online(agent: Agent, env: SimEnv, expert: Expert, *, env_steps: int = 5_000,
                 demos: int = 5, max_episodes: int = 10_000, pretrain: int | None = None,
                 eval_every: int = 1, final_eval: int = 0, seed: int = 0,
                 progress: bool = True,
                 after_pretrain: Callable[[], None] | None = None) -> LoopResult:
    """Learn online for a fixed number of training env steps (so a fixed number of updates:
    what is learned never depends on the machine's speed or load): demos first, then `pretrain`
    updates on demo-only batches (Agent.pretrain; None: the config's runtime.pretrain_updates),
    then alternate a training episode (updates at the config's train ratio) and, every
    `eval_every` episodes, one evaluation episode (eval mode, not stored); then `final_eval`
    more evaluation episodes with the final policy. Wall time is measured, never a budget.
    `after_pretrain()` is called once between pretraining and the first episode."""
    with tempfile.TemporaryDirectory(prefix="myoe-replay-") as directory:
        replay = in_process_replay(env.spec, directory, seed)
        for i in range(demos):
            insert_episode(replay, expert_episode(env, expert, seed + i).columns, "demos", i,
                           is_expert=True)
        pretrain = agent.config.runtime.pretrain_updates if pretrain is None else pretrain
        first, start = agent.step, time.monotonic()
        learner = in_process_learner(agent, replay, first + (pretrain if demos else 0))
        if learner.pretraining_left():
            learner.pretrain_phase()
        if after_pretrain is not None:
            after_pretrain()
        result = LoopResult([], [], 0, 0, 0.0, {})
        # the actor's schedule: one evaluation episode after every `eval_every` training ones
        runner = LocalRunner(env, agent, ActorSettings(eval_interval=eval_every, eval_episodes=1,
                                                       wait_for_weights=False),
                             on_chunk=replay_sink(replay, "train"))
        while len(result.train_success) < max_episodes:
            if runner.next_mode == "train":
                if result.env_steps >= env_steps:
                    break
                learner.train_owed()
            end = runner.episode().end
            if end.mode == "eval":
                result.eval_success.append(end.success)
                continue
            result.env_steps += end.length
            learner.owe(end.length)
            result.train_success.append(end.success)
            if progress:
                _report(result, agent.step - first, result.env_steps, time.monotonic() - start,
                        env_steps)
        learner.train_owed()  # the last episode's updates too: pretrain + env steps / per_update
    for _ in range(final_eval):
        result.eval_success.append(runner.episode(mode="eval").end.success)
    result.updates, result.last_metrics = agent.step - first, learner.last_metrics
    result.seconds = time.monotonic() - start
    return result


def _report(result: LoopResult, updates: int, steps: int, elapsed: float, total: int) -> None:
    n = len(result.train_success)
    if n % 10:
        return
    eta = max(total - steps, 0) / max(steps / max(elapsed, 1e-9), 1e-9)
    print(f"[train_online] {n} episodes, {steps}/{total} env steps, {updates} updates "
          f"({updates / max(elapsed, 1e-9):.1f}/s), train success (last 10) "
          f"{np.mean(result.train_success[-10:]):.2f}, eval success (last 20) "
          f"{result.success_rate():.2f}, {elapsed:.0f} s, ETA {eta:.0f} s",
          file=sys.stderr, flush=True)
