"""Episodes in this process, made the way the graph's actor makes them.

A LocalRunner drives one simulated env (env_api.SimEnv) through the actor's own loop
(core.loops.actor_loop.ActorLoop): the same eval schedule, episode buffer, drawn actions and
chunks as the actor node, called instead of messaged. Each observation becomes an episode row
(env_api.observation_row), the loop answers with the action the env steps with (within the
robot's bounds) and keeps the action as drawn; the chunks it hands over go to `on_chunk` (the
in-process replay, or nothing), and `episode()` returns the episode's end (core.loops.actor_loop
.EpisodeEnd) with its columns when the episode is whole. So the in-process runner, the small
training loop of the tests (myoe_lab.train_online), the ablation, the regret probe's data and the
scripted demos all assemble episodes in one place, the one the graph's actor uses.

A scripted expert takes the agent's place through ExpertActing (its action, clipped to the
robot's bounds, is both the action and the one the episode keeps: a demo keeps what the robot
received).
"""

from __future__ import annotations

import dataclasses
import itertools
import logging
from collections.abc import Callable
from typing import Any

import numpy as np

from myoe_agent.core.data.episode import Episode, EpisodeError
from myoe_agent.core.loops.actor_loop import ActorLoop, ActorSettings, ChunkOut, EpisodeEnd
from myoe_robot_interface.env_api import Expert, Obs, SimEnv, observation_row

LOG = logging.getLogger(__name__)


@dataclasses.dataclass(frozen=True)
class Finished:
    """An episode run by a LocalRunner: its end (counts, return, success) and its columns."""

    end: EpisodeEnd
    columns: Episode  # the whole episode, whatever went to on_chunk


class LocalRunner:
    """One env, one ActorLoop; see the module docstring. `seed`: of the first reset (then the
    env's own stream, as the robot's reset seeds only its first episode)."""

    def __init__(self, env: SimEnv, acting: Any, settings: ActorSettings | None = None, *,
                 seed: int | None = None,
                 on_chunk: Callable[[ChunkOut], None] | None = None, log: Any = LOG,
                 ) -> None:
        settings = settings or ActorSettings(wait_for_weights=False)
        if settings.chunk_length:
            raise ValueError("a LocalRunner keeps whole episodes (chunk_length 0)")
        self.env, self.acting, self.on_chunk = env, acting, on_chunk
        self.store_eval = settings.store_eval_episodes
        self.see = getattr(acting, "see", None)  # ExpertActing reads the env's observation
        # the loop hands over every episode, eval ones too: Finished has the columns of each
        self.actor = ActorLoop(acting, env.spec,
                               dataclasses.replace(settings, store_eval_episodes=True), log)
        self.next_id = 0
        self._seed = seed

    @property
    def next_mode(self) -> str:
        """The mode the next episode starts in (the eval schedule's)."""
        return self.actor.current_mode

    def episode(self, seed: int | None = None, mode: str | None = None) -> Finished:
        """Run one episode: reset (with `seed`, else the first reset's seed once, else the
        env's stream), then observe and step until its last observation. `mode` runs it in that
        mode outside the schedule (a round under way ends, ActorLoop.set_mode)."""
        if seed is None:
            seed, self._seed = self._seed, None
        before = self.actor.mode
        if mode is not None and mode != self.actor.current_mode:
            self.actor.set_mode(mode)
        try:
            return self._run(self.env.reset(seed))
        finally:
            if self.actor.mode != before:
                self.actor.set_mode(before)

    def _run(self, obs: Obs) -> Finished:
        episode_id, self.next_id = self.next_id, self.next_id + 1
        for step in itertools.count():
            if self.see is not None:
                self.see(obs)
            out = self.actor.observe(observation_row(obs), episode_id, step)
            if out is None:
                raise EpisodeError(f"the env's observation {episode_id}/{step} was refused")
            deliver(self.actor, out.chunks, self._sink)
            if out.ended is not None:  # its one chunk, the final: whole episodes
                return Finished(out.ended, out.chunks[-1].columns)
            obs = self.env.step(out.action)
        raise AssertionError("itertools.count() ended")

    def _sink(self, chunk: ChunkOut) -> None:
        """on_chunk for train episodes, and eval ones only when the settings store them."""
        if self.on_chunk is not None and (chunk.mode == "train" or self.store_eval):
            self.on_chunk(chunk)


class BatchRunner:
    """N envs stepped in lockstep (an EnvBatch of myoe_sim_bridge: an env whose episode ends
    starts its next on its own) through one ActorLoop of N slots (observe_batch): the
    in-process twin of a batched sim bridge and its actor. `run(steps)` goes on until that many
    env steps are done; the chunks go to `on_chunk`, the episodes that end to `ended`."""

    def __init__(self, envs: Any, acting: Any, settings: ActorSettings | None = None, *,
                 seed: int | None = None,
                 on_chunk: Callable[[ChunkOut], None] | None = None, log: Any = LOG) -> None:
        settings = settings or ActorSettings(wait_for_weights=False)
        self.envs, self.on_chunk, self.seed = envs, on_chunk, seed
        self.actor = ActorLoop(acting, envs.spec, settings, log, num_envs=len(envs))
        self.ended: list[EpisodeEnd] = []
        self._obs: list[Obs] | None = None  # the envs' current observations, once reset

    def run(self, steps: int) -> int:
        """Step every env until `steps` env steps are done (at least); how many were."""
        obs = self.envs.reset(self.seed) if self._obs is None else self._obs
        done = 0
        while done < steps:
            keys = self.envs.keys
            out = self.actor.observe_batch([observation_row(o) for o in obs],
                                           [k[0] for k in keys], [k[1] for k in keys])
            if out is None:
                raise EpisodeError("the env batch's observations were refused")
            deliver(self.actor, out.chunks, self.on_chunk)
            self.ended += out.ended
            obs, _ = self.envs.step(list(out.actions))
            done += sum(1 for o in obs if not o["is_first"])
        self._obs = obs
        return done


def deliver(actor: ActorLoop, chunks: list[ChunkOut],
            sink: Callable[[ChunkOut], None] | None) -> None:
    """Hand the loop's chunks to `sink` (in this process an insert is answered at once)."""
    for chunk in chunks:
        if sink is not None:
            sink(chunk)
        actor.insert_answered(True)


class ExpertActing:
    """A scripted expert in the agent's place (act_drawn, initial_state) for one env: the
    runner hands it each observation of the env (`see`) before the actor asks it to act, so the
    expert reads the env's own observation and, on reset, the env (privileged state)."""

    config_hash = "scripted-expert"

    def __init__(self, env: SimEnv, expert: Expert) -> None:
        self.env, self.expert = env, expert
        self._obs: Obs | None = None

    def see(self, obs: Obs) -> None:
        self._obs = obs

    def initial_state(self, batch: int) -> dict:
        return {}

    def act_drawn(self, batch: dict[str, np.ndarray], state: Any, mode: Any
                  ) -> tuple[np.ndarray, np.ndarray, dict]:
        if len(batch["is_first"]) != 1:
            raise ValueError("a scripted expert acts in one env")
        if batch["is_first"][0]:
            self.expert.reset(self.env)
        action = self.env.spec.clip_action(np.asarray(self.expert.act(self._obs), np.float32))
        return action[None], action[None].copy(), {}


def agent_episode(env: SimEnv, agent: Any, mode: str, seed: int | None = None) -> Finished:
    """One episode of `agent` in `mode` (its own recurrent state from the first step)."""
    return LocalRunner(env, agent, ActorSettings(mode=mode, wait_for_weights=False)).episode(
        seed)


def expert_episode(env: SimEnv, expert: Expert, seed: int | None = None) -> Finished:
    """One episode of a scripted expert (a demo: the actions kept are the robot's)."""
    return LocalRunner(env, ExpertActing(env, expert)).episode(seed)
