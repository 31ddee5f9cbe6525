"""An evaluation round stepped as one batch of envs: the round a LocalRunner's schedule owes
(a round of `eval_episodes` after every `eval_interval` training episodes), its episodes run
side by side on envs of their own with one batched policy forward per step for all of them,
instead of one after the other on the training env with a forward per env step.

The episodes are the schedule's own: they count in the runner's loop (its eval_episodes and
env_steps, what EpisodeEnd reports), with the runner's episode ids and the policy's current
weights; only their envs differ (each eval env's own seeded stream, so the training env's
resets no longer depend on how many eval episodes ran before them).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

from myoe_agent.core.loops.actor_loop import ActorLoop, ActorSettings, ChunkOut
from myoe_agent.core.loops.local_runner import Finished, LocalRunner, deliver
from myoe_robot_interface.env_api import SimEnv, observation_row


class EvalRound:
    """`run()` plays the eval round `runner` owes on `envs` (at most len(envs) at once)."""

    def __init__(self, runner: LocalRunner, envs: Sequence[SimEnv]) -> None:
        if not envs:
            raise ValueError("an eval round needs at least one env")
        self.runner, self.envs = runner, list(envs)
        self.actor = ActorLoop(runner.acting, runner.env.spec, ActorSettings(
            mode="eval", store_eval_episodes=True, wait_for_weights=False), runner.actor.log,
            num_envs=len(self.envs))

    def run(self) -> list[Finished]:
        left, done = self.runner.actor.take_eval_round(), []
        while left > 0:
            n = min(left, len(self.envs))
            done += self._together(self.envs[:n])
            left -= n
        return done

    def _together(self, envs: list[SimEnv]) -> list[Finished]:
        first = self.runner.next_id
        self.runner.next_id += len(envs)
        ids, steps = list(range(first, first + len(envs))), [0] * len(envs)
        obs = [env.reset(None) for env in envs]
        columns: dict[int, dict] = {}
        ended: dict[int, object] = {}

        def keep(chunk: ChunkOut) -> None:
            columns[chunk.episode_id] = chunk.columns

        while len(ended) < len(envs):
            out = self.actor.observe_batch([observation_row(o) for o in obs], ids, steps)
            if out is None:
                raise RuntimeError("an eval env's observation was refused")
            deliver(self.actor, out.chunks, keep)
            ended.update((end.episode_id, end) for end in out.ended)
            for i, env in enumerate(envs):  # an env whose episode ended repeats its last row
                if ids[i] not in ended:
                    obs[i], steps[i] = env.step(out.actions[i]), steps[i] + 1
        return [Finished(self._counted(ended[i]), columns[i]) for i in ids]

    def _counted(self, end):
        """The episode's end with the runner's counts after it, as if its loop had run it."""
        counts, loop = self.runner.actor.counts, self.runner.actor
        counts["eval_episodes"] += 1
        counts["env_steps"] += end.length
        return dataclasses.replace(end, train_episodes=counts["train_episodes"],
                                   eval_episodes=counts["eval_episodes"],
                                   env_steps=counts["env_steps"],
                                   policy_version=loop.policy_version)
