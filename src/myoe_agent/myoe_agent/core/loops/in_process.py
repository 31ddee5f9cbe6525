"""The replay server's store and the learner's loop in this process, for the runners that call
the graph's parts instead of messaging them (myoe_lab's in-process evaluation runner and
train_online, the regret probe, the tests): a ReplayService with no rate limit (the caller keeps
the train ratio's cadence, LearnerLoop.owe / train_owed), a LearnerLoop over it in this thread,
and a LocalRunner sink that stores each chunk as the actor node sends it.
"""

from __future__ import annotations

import logging
from collections.abc import Callable

from myoe_agent.core.data.episode import Episode
from myoe_agent.core.loops.actor_loop import ChunkOut
from myoe_agent.core.loops.learner_loop import LearnerLoop, LearnerSettings
from myoe_agent.core.replay.chunks import Chunk
from myoe_agent.core.replay.server import ReplayConfig, ReplayService
from myoe_agent.core.runtime.agent import Agent
from myoe_agent.core.runtime.update_batches import service_sample
from myoe_robot_interface.spec import RobotSpec

LOG = logging.getLogger(__name__)


def in_process_replay(spec: RobotSpec, directory: str, seed: int = 0,
                      demo_paths: tuple[str, ...] = ()) -> ReplayService:
    """A ReplayService for one process: no train ratio (the caller keeps the cadence), no
    waiting, sampling from the first step, room for a million steps in each table; the expert
    episode files of `demo_paths` loaded as the replay server node loads them."""
    config = ReplayConfig(capacity=1_000_000, positive_capacity=1_000_000,
                          samples_per_insert=0.0, min_size_to_sample=1, max_sample_wait_s=0.0,
                          seed=seed)
    return ReplayService(spec, directory, config, demo_paths, logger=LOG)


def insert_episode(replay: ReplayService, episode: Episode, source: str, episode_id: int,
                   is_expert: bool = False) -> None:
    """Store one whole (unlabelled) episode; the replay labels it."""
    result = replay.insert(Chunk(episode, source, episode_id, 0, True, is_expert=is_expert))
    if not result.accepted:
        raise RuntimeError(result.message)


def replay_sink(replay: ReplayService, source: str) -> Callable[[ChunkOut], None]:
    """A LocalRunner's on_chunk: each chunk stored in `replay` as the actor node sends it."""
    def insert(chunk: ChunkOut) -> None:
        result = replay.insert(Chunk(chunk.columns, source, chunk.episode_id, chunk.index,
                                     chunk.final, mode=chunk.mode))
        if not result.accepted:
            raise RuntimeError(result.message)
    return insert


def in_process_learner(agent: Agent, replay: ReplayService,
                       pretrain_updates: int | None = None) -> LearnerLoop:
    """The learner's loop over `replay` in this thread: batches sampled between updates, no
    weights to publish (the acting agent is the trained one), nothing written to disk; a
    positive batch per update when the config's runtime.positive_batches says so."""
    settings = LearnerSettings(run_dir="", prefetch_depth=0,
                               use_positive_table=agent.config.runtime.positive_batches)
    return LearnerLoop(agent, settings, service_sample(replay, agent.sequence_length), None, LOG,
                       replay_stats=replay.stats, pretrain_updates=pretrain_updates)
