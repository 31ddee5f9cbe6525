"""N environments of one task stepped in lockstep, without ROS: what the sim bridge serves
with num_envs > 1 (and what the bench's in-process loop drives).

Every env runs episodes of its own: its own episode ids (one counter for the batch, so an id
is unique across the envs), its own seed stream and goals. `reset(seed)` starts a new episode
in every env (env i seeded with seed * N + i: distinct for every env and seed, and the plain
seed for N = 1); `step(actions)` applies one action per env, except to an env whose last
observation ended its episode: that env starts its next episode on its own (its random stream
goes on) while the others step, so the batch never waits for an episode to end.
`step(actions, first)` steps only the envs first .. first + len(actions) - 1 (a group of a
bridge that steps in groups). With `auto_restart` False (the bridge of one env, as a hardware
driver behaves) an env whose episode has ended waits for the next `reset` instead
(`waiting(i)`), and stepping it is an error.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from myoe_robot_interface.env_api import Obs, SimEnv


@dataclasses.dataclass
class Finished:
    """An env's episode that has just ended."""

    env: int
    episode_id: int
    steps: int
    episode_return: float
    success: bool


class EnvBatch:
    """See the module docstring. `keys` are the (episode_id, step) of each env's current
    observation, which the actions must answer."""

    def __init__(self, envs: Sequence[SimEnv], auto_restart: bool = True) -> None:
        if not envs:
            raise ValueError("an env batch needs at least one env")
        self.envs = list(envs)
        self.auto_restart = auto_restart
        self.spec = self.envs[0].spec
        n = len(self.envs)
        self.episode_ids, self.steps = [0] * n, [0] * n
        self.last: list[Obs | None] = [None] * n
        self.returns, self.succeeded = [0.0] * n, [False] * n
        self.running = False
        self._next_id = 0

    def __len__(self) -> int:
        return len(self.envs)

    @staticmethod
    def env_seed(seed: int, env: int, num_envs: int) -> int:
        return seed * num_envs + env

    @property
    def keys(self) -> list[tuple[int, int]]:
        return list(zip(self.episode_ids, self.steps))

    def waiting(self, i: int) -> bool:
        """Env i's episode has ended and, without auto_restart, it waits for a reset."""
        return not self.auto_restart and bool(self.last[i]["is_last"])

    def interrupt(self) -> tuple[list[Obs], list[Finished]]:
        """End every running episode at its current step (before a reset in the middle): the
        current observations, each with is_last set (an env whose episode had just ended
        repeats its last one), and the episodes that so end."""
        out, finished = [], []
        for i, obs in enumerate(self.last):
            obs = dict(obs, is_last=True)
            if not self.last[i]["is_last"]:
                finished.append(self._finished(i))
            self.last[i] = obs
            out.append(obs)
        self.running = False
        return out, finished

    def reset(self, seed: int | None = None) -> list[Obs]:
        """A new episode in every env; `seed` None continues each env's stream."""
        n = len(self.envs)
        out = [env.reset(None if seed is None else self.env_seed(seed, i, n))
               for i, env in enumerate(self.envs)]
        for i, obs in enumerate(out):
            self._start(i, obs)
        self.running = True
        return out

    def step(self, actions: Sequence[np.ndarray],
             first: int | None = None) -> tuple[list[Obs], list[Finished]]:
        """One action per env, or per env of envs first.. when `first` is given (already within
        the spec's bounds; ignored for an env whose episode has ended, which starts its next
        one): their next observations, and the episodes that ended with them."""
        if first is None:
            if len(actions) != len(self.envs):
                raise ValueError(f"{len(actions)} actions for {len(self.envs)} envs")
            first = 0
        elif first < 0 or len(actions) == 0 or first + len(actions) > len(self.envs):
            raise ValueError(f"{len(actions)} actions from env {first} for {len(self.envs)} "
                             f"envs")
        ended = [i for i in range(first, first + len(actions)) if self.waiting(i)]
        if ended:
            raise ValueError(f"env {ended[0]}'s episode has ended: it waits for a reset")
        out, finished = [], []
        for i, action in enumerate(actions, first):
            env = self.envs[i]
            if self.last[i]["is_last"]:
                obs = env.reset(None)
                self._start(i, obs)
            else:
                obs = env.step(action)
                self.steps[i] += 1
                self.returns[i] += float(obs["reward"])
                self.succeeded[i] = self.succeeded[i] or bool(obs["success"])
                self.last[i] = obs
                if obs["is_last"]:
                    finished.append(self._finished(i))
            out.append(obs)
        return out, finished

    def _start(self, i: int, obs: Obs) -> None:
        self._next_id += 1
        self.episode_ids[i], self.steps[i] = self._next_id, 0
        self.returns[i], self.succeeded[i] = 0.0, False
        self.last[i] = obs

    def _finished(self, i: int) -> Finished:
        return Finished(i, self.episode_ids[i], self.steps[i], self.returns[i],
                        self.succeeded[i])

    def close(self) -> None:
        for env in self.envs:
            env.close()
