"""A small in-process online training loop: demos, acting, labelling, replay, updates, evaluation.

For core tests and benchmarks only (the product runs the same steps as ROS nodes with the replay
server). `SequenceReplay` keeps each table as one stream of steps (episodes back to back) and
samples uniform windows of batch x length that may cross episode boundaries (is_first marks
them), the batch format of the replay server. The loop follows the reference: every episode goes
to the main table, successful and expert ones also to the positive table, and each train step is
one update on a main batch (plus one on a positive batch when the config asks for it).
"""

from __future__ import annotations

import dataclasses
import sys
import time
from collections.abc import Callable

import numpy as np

from myoe_agent.core.agent import Agent
from myoe_agent.core.demo_mix import demo_rows, mix_demos
from myoe_agent.core.episode import Episode, column_dtype
from myoe_agent.core.labels import is_positive, label_episode
from myoe_robot_interface.env_api import Expert, SimEnv
from myoe_robot_interface.spec import IMAGE_PREFIX


class SequenceReplay:
    """Episodes as one stream of rows; samples windows of `length` rows uniformly."""

    def __init__(self, capacity: int = 1_000_000, seed: int = 0) -> None:
        self.capacity = capacity
        self._chunks: list[Episode] = []
        self._stream: Episode | None = None
        self._rng = np.random.default_rng(seed)

    def __len__(self) -> int:
        return sum(len(c["reward"]) for c in self._chunks)

    def add(self, episode: Episode) -> None:
        self._chunks.append(episode)
        while len(self) > self.capacity and len(self._chunks) > 1:
            self._chunks.pop(0)
        self._stream = None

    def sample(self, batch: int, length: int) -> Episode:
        if self._stream is None:
            keys = self._chunks[0].keys()
            self._stream = {k: np.concatenate([c[k] for c in self._chunks]) for k in keys}
        rows = len(self._stream["reward"])
        if rows < length:
            reps = -(-length // rows)  # too little data yet: repeat the stream
            stream = {k: np.concatenate([v] * reps) for k, v in self._stream.items()}
            rows *= reps
        else:
            stream = self._stream
        starts = self._rng.integers(0, rows - length + 1, batch)
        index = starts[:, None] + np.arange(length)[None]
        return {k: v[index] for k, v in stream.items()}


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


def collect_episode(env: SimEnv, act: Callable[[dict, bool], np.ndarray],
                    seed: int | None = None) -> Episode:
    """Run one episode; `act(obs, is_first)` gives the action (in the spec's bounds)."""
    spec = env.spec
    rows: list[dict[str, np.ndarray]] = []
    obs = env.reset(seed)
    while True:
        row = {"reward": obs["reward"], "success": obs["success"], "is_first": obs["is_first"],
               "is_last": obs["is_last"], "is_terminal": obs["is_terminal"]}
        if spec.state_dim:
            row["state"] = obs["state"]
        if spec.goal_dim:
            row["goal"] = obs["goal"]
        for cam in spec.camera_names:
            row[IMAGE_PREFIX + cam] = obs["images"][cam]
        action = np.zeros(spec.action_dim, np.float32)
        if not obs["is_last"]:
            action = spec.clip_action(act(obs, bool(obs["is_first"])))
        row["action"] = action
        rows.append(row)
        if obs["is_last"]:
            break
        obs = env.step(action)
    return {k: np.asarray([r[k] for r in rows]).astype(column_dtype(k)) for k in rows[0]}


def agent_policy(agent: Agent, mode: str) -> Callable[[dict, bool], np.ndarray]:
    """act(obs, is_first) for one environment, keeping the agent's recurrent state."""
    state = {"s": None}
    keys = agent.model.obs_keys

    def act(obs: dict, is_first: bool) -> np.ndarray:
        batch = {}
        for key in keys:
            value = obs["images"][key[len(IMAGE_PREFIX):]] if key.startswith(IMAGE_PREFIX) \
                else obs[key]
            batch[key] = np.asarray(value)[None]
        batch["is_first"] = np.array([is_first])
        action, state["s"] = agent.act(batch, state["s"], mode)
        return action[0]
    return act


def expert_policy(env: SimEnv, expert: Expert) -> Callable[[dict, bool], np.ndarray]:
    def act(obs: dict, is_first: bool) -> np.ndarray:
        if is_first:
            expert.reset(env)
        return expert.act(obs)
    return act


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
    cfg = agent.config.runtime
    main, positive = SequenceReplay(seed=seed), SequenceReplay(seed=seed + 1)
    expert_table = SequenceReplay(seed=seed + 2)
    for i in range(demos):
        episode = label_episode(collect_episode(env, expert_policy(env, expert), seed + i), True)
        main.add(episode)
        positive.add(episode)
        expert_table.add(episode)
    start, updates, steps, owed = time.monotonic(), 0, 0, 0.0
    result = LoopResult([], [], 0, 0, 0.0, {})
    per_update = cfg.batch_size * cfg.sequence_length / cfg.train_ratio  # env steps / update
    mixed = demo_rows(agent.batch_size, cfg.demo_fraction) if demos else 0

    def train_owed() -> None:
        nonlocal updates, owed
        while owed >= 1.0:
            batch = main.sample(agent.batch_size, agent.sequence_length)
            if mixed:
                batch = mix_demos(batch, expert_table.sample(mixed, agent.sequence_length))
            pos = positive.sample(agent.batch_size, agent.sequence_length) \
                if cfg.positive_batches else None
            result.last_metrics = agent.train(batch, pos)
            updates, owed = updates + 1, owed - 1.0

    pretrain = cfg.pretrain_updates if pretrain is None else pretrain
    for _ in range(pretrain if demos else 0):
        result.last_metrics = agent.pretrain(
            expert_table.sample(agent.batch_size, agent.sequence_length))
        updates += 1
    if after_pretrain is not None:
        after_pretrain()

    for episode_index in range(max_episodes):
        if steps >= env_steps:
            break
        train_owed()
        episode = label_episode(collect_episode(env, agent_policy(agent, "train")), False)
        steps += len(episode["reward"]) - 1
        owed += (len(episode["reward"]) - 1) / per_update
        main.add(episode)
        if is_positive(episode):
            positive.add(episode)
        result.train_success.append(bool(episode["success"].any()))
        if (episode_index + 1) % eval_every == 0:
            evaluation = collect_episode(env, agent_policy(agent, "eval"))
            result.eval_success.append(bool(evaluation["success"].any()))
        if progress:
            _report(result, updates, steps, time.monotonic() - start, env_steps)
    train_owed()  # the last episode's updates too: pretrain + env steps / per_update in all
    for _ in range(final_eval):
        evaluation = collect_episode(env, agent_policy(agent, "eval"))
        result.eval_success.append(bool(evaluation["success"].any()))
    result.updates, result.env_steps = updates, steps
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
