"""What the actor says while it runs: one line per finished episode and, every `period_s`, a
rate line (env steps/s and episodes since the last one), so a run on an arm shows its progress
in the actor's own log, not only on the episode_result topic."""

from __future__ import annotations

from collections.abc import Callable

from myoe_agent.core.loops.actor_loop import EpisodeEnd


class EpisodeReport:
    def __init__(self, clock: Callable[[], float], period_s: float = 30.0) -> None:
        self.clock, self.period_s = clock, period_s
        self._mark: tuple[float, int, int] | None = None  # (time, env steps, episodes)

    @staticmethod
    def episode(end: EpisodeEnd) -> str:
        return (f"episode {end.episode_id} ({end.mode}) | {end.length} steps | return "
                f"{end.episode_return:.2f} | success {end.success} | policy v{end.policy_version}"
                f" | {end.train_episodes} train, {end.eval_episodes} eval episodes")

    def rate(self, env_steps: int, episodes: int) -> str | None:
        """The rate line when `period_s` has passed since the last one (the first call only
        starts the clock), else None."""
        now = self.clock()
        if self._mark is None:
            self._mark = (now, env_steps, episodes)
            return None
        then, steps, done = self._mark
        if now - then < self.period_s:
            return None
        self._mark = (now, env_steps, episodes)
        return (f"{(env_steps - steps) / (now - then):.1f} env steps/s, {episodes - done} "
                f"episodes in the last {now - then:.0f} s ({env_steps} env steps in all)")
