"""The actor's decisions without ROS (core.loops.actor_loop, core.runtime.weight_swap): the eval
schedule, episodes and their ids, chunks, weights refused or applied, reset retries, the stop. A
fake agent acts, a fake clock stands in for time; no DDS, no timing asserted."""

from __future__ import annotations

import threading
import types

import numpy as np
import pytest
import torch
from fake_log import Log

from myoe_agent.core.loops.actor_loop import STOP_WAIT_S, WAITING_LOG_S, ActorLoop, ActorSettings
from myoe_agent.core.runtime import weights_codec
from myoe_robot_interface.spec import RobotSpec

SPEC = RobotSpec("fake", "reach", state_dim=3, action_dim=2, action_low=(-1.0, -1.0),
                 action_high=(1.0, 1.0))
STEPS = 4  # actions per episode (5 observation rows)


class FakeAgent:
    config_hash = "a" * 64

    def __init__(self) -> None:
        self.modes: list[str] = []
        self.loaded: list[dict] = []

    def act(self, batch, state, mode):
        self.modes.append(mode)
        assert batch["state"].shape == (1, 3) and batch["is_first"].shape == (1,)
        return np.full((1, 2), 0.5, np.float32), {"t": 0 if state is None else state["t"] + 1}

    # as core.runtime.agent: the action, it as drawn, state
    def act_drawn(self, batch, state, mode):
        action, state = self.act(batch, state, mode)
        return action, action, state

    def load_acting_weights(self, tensors) -> None:
        if "policy.w" not in tensors:
            raise ValueError("lacks policy.w")
        self.loaded.append(tensors)


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def make_loop(**settings):
    agent, log, clock = FakeAgent(), Log(), Clock()
    settings.setdefault("wait_for_weights", False)
    loop = ActorLoop(agent, SPEC, ActorSettings(**settings), log, clock)
    return loop, agent, log, clock


def row(t: int, last: bool = False, success: bool = False) -> dict[str, np.ndarray]:
    return {"state": np.full(3, t, np.float32), "reward": np.float32(1.0 if t else 0.0),
            "success": np.bool_(success), "is_first": np.bool_(t == 0),
            "is_last": np.bool_(last), "is_terminal": np.bool_(False)}


def run_episode(loop, episode_id: int, success_at: int = -1):
    """Feed one episode of STEPS actions; returns the StepOuts."""
    outs = []
    for t in range(STEPS + 1):
        outs.append(loop.observe(row(t, t == STEPS, t == success_at), episode_id, t))
    return outs


def weights_msg(version: int, config_hash: str = FakeAgent.config_hash, damaged: bool = False):
    payload, digest = weights_codec.encode({"policy.w": torch.ones(2, 2)})
    if damaged:
        payload = payload[:-1] + bytes([payload[-1] ^ 0xFF])
    return types.SimpleNamespace(version=version, config_hash=config_hash, payload=payload,
                                 checksum=digest, format=weights_codec.FORMAT)


@pytest.fixture
def closing():
    loops = []
    yield loops.append
    for loop in loops:
        loop.close()


def test_an_episode_ends_with_its_id_counts_and_one_final_chunk(closing):
    loop, agent, _, _ = make_loop()
    closing(loop)
    outs = run_episode(loop, episode_id=7, success_at=3)
    assert all(o.action is not None for o in outs[:-1]) and outs[-1].action is None
    assert [len(o.chunks) for o in outs] == [0] * STEPS + [1]  # whole episodes by default
    chunk, ended = outs[-1].chunks[0], outs[-1].ended
    assert (chunk.episode_id, chunk.index, chunk.final, chunk.mode) == (7, 0, True, "train")
    assert len(chunk.columns["reward"]) == STEPS + 1
    np.testing.assert_array_equal(chunk.columns["action"][-1], [0.0, 0.0])  # none after the last
    assert (ended.episode_id, ended.mode, ended.length, ended.train_episodes) == (7, "train",
                                                                                  STEPS, 1)
    assert ended.success and ended.episode_return == pytest.approx(STEPS)
    assert loop.counts["env_steps"] == STEPS and loop.counts["chunks_sent"] == 1
    assert loop.inserts_in_flight == 1
    run_episode(loop, episode_id=8)
    assert loop.counts["env_steps"] == 2 * STEPS and loop.counts["train_episodes"] == 2


def test_long_episodes_go_in_chunks_of_chunk_length(closing):
    loop, _, _, _ = make_loop(chunk_length=2)
    closing(loop)
    chunks = [c for o in run_episode(loop, 3) for c in o.chunks]
    assert [(c.index, c.final, len(c.columns["reward"])) for c in chunks] == [
        (0, False, 2), (1, False, 2), (2, True, 1)]


def test_eval_rounds_follow_the_schedule_and_eval_episodes_are_not_sent(closing):
    loop, agent, _, _ = make_loop(eval_interval=2, eval_episodes=1)
    closing(loop)
    modes = []
    for episode in range(6):
        out = run_episode(loop, episode)[-1]
        modes.append(out.ended.mode)
        assert len(out.chunks) == (out.ended.mode == "train")
    assert modes == ["train", "train", "eval", "train", "train", "eval"]
    assert agent.modes == [m for m in modes for _ in range(STEPS)]  # the agent acted so
    assert loop.counts["train_episodes"] == 4 and loop.counts["eval_episodes"] == 2
    stored, _, _, _ = make_loop(eval_interval=1, eval_episodes=1, store_eval_episodes=True)
    closing(stored)
    run_episode(stored, 0)
    assert [c.mode for c in run_episode(stored, 1)[-1].chunks] == ["eval"]


def test_set_mode_switches_and_ends_a_round(closing):
    loop, _, _, _ = make_loop(eval_interval=1, eval_episodes=3)
    closing(loop)
    run_episode(loop, 0)
    assert loop.current_mode == "eval"
    assert loop.set_mode("train") == (True, "mode is train") and loop.current_mode == "train"
    assert loop.set_mode("explore")[0] is False and loop.current_mode == "train"
    assert loop.set_mode("eval")[0] and run_episode(loop, 1)[-1].ended.mode == "eval"
    with pytest.raises(ValueError, match="mode must be one of"):
        ActorSettings(mode="explore")


def test_an_observation_out_of_order_is_refused_and_counted(closing):
    loop, _, log, _ = make_loop()
    closing(loop)
    assert loop.observe(row(1), 5, 1) is None  # no episode running
    assert loop.counts["bad_observations"] == 1 and log.said("error", "observation 5/1 refused")
    assert loop.observe(row(0), 6, 0).action is not None
    assert loop.counts["env_steps"] == 0


def test_weights_with_another_config_hash_or_damaged_are_refused(closing):
    loop, agent, log, _ = make_loop()
    closing(loop)
    loop.weights.decode(weights_msg(3, config_hash="b" * 64))
    loop.weights.decode(weights_msg(4, damaged=True))
    run_episode(loop, 0)
    assert loop.counts["weights_refused"] == 2 and loop.policy_version == 0 and not agent.loaded
    assert log.said("error", "weights v3 refused: config hash bbbbbbbbbbbb is not this actor's")
    assert log.said("error", "weights v4 refused: weights checksum mismatch")
    loop.weights.decode(weights_msg(5))
    assert loop.policy_version == 0, "swapped in only between two steps"
    out = loop.observe(row(0), 1, 0)
    assert loop.policy_version == 5 and out.action is not None and len(agent.loaded) == 1
    assert loop.counts["weights_applied"] == 1
    msg = weights_msg(6)
    payload, digest = weights_codec.encode({"other": torch.ones(1)})
    msg.payload, msg.checksum = payload, digest
    loop.weights.decode(msg)
    loop.observe(row(1), 1, 1)
    assert loop.policy_version == 5 and loop.counts["weights_refused"] == 3  # the agent refused


def test_offered_weights_are_decoded_off_the_caller(closing):
    loop, agent, _, _ = make_loop()
    closing(loop)
    loop.weights.offer(weights_msg(2))
    done = threading.Event()
    for _ in range(600):  # a deadline only to fail
        if loop.weights._decoded is not None or done.wait(0.05):
            break
    assert loop.ready_to_start() and loop.policy_version == 0  # not waiting for weights
    loop.observe(row(0), 0, 0)
    assert loop.policy_version == 2


def test_the_first_episode_waits_for_weights_and_says_so_every_30_s(closing):
    loop, _, log, clock = make_loop(wait_for_weights=True, weights_topic="/w")
    closing(loop)
    assert not loop.ready_to_start() and not loop.ready_to_start()
    clock.now += WAITING_LOG_S
    assert not loop.ready_to_start()
    assert log.said("info", "waiting for the first weights on /w") == 2
    loop.weights.decode(weights_msg(1))
    assert loop.ready_to_start() and loop.policy_version == 1


def test_a_failed_reset_is_tried_again_then_ends_the_run(closing):
    loop, _, log, _ = make_loop(reset_retries=2)
    closing(loop)
    assert loop.reset_answered(False, "arm stuck") == "retry"
    assert loop.reset_answered(True, "") == "done"  # a success starts the count over
    assert [loop.reset_answered(False, "arm stuck") for _ in range(3)] == ["retry", "retry",
                                                                         "fail"]
    assert loop.failure == "the robot's reset failed 3 times: arm stuck"
    assert log.said("warning", "reset failed (2/3): arm stuck") == 1
    assert log.said("error", "ending the run") == 1
    none, _, _, _ = make_loop(reset_retries=0)
    closing(none)
    assert none.reset_answered(False, "no") == "fail"


def test_the_stop_waits_for_the_last_inserts_or_the_deadline(closing):
    loop, _, log, clock = make_loop(max_episodes=2)
    closing(loop)
    assert loop.next_episode()
    run_episode(loop, 0)
    loop.insert_answered(True)
    assert loop.next_episode()
    run_episode(loop, 1)
    assert not loop.next_episode(), "two episodes done"
    assert loop.inserts_in_flight == 1 and not loop.may_finish()
    loop.insert_answered(False, "disk full")
    assert loop.may_finish() and loop.counts["chunks_refused"] == 1
    late, _, late_log, late_clock = make_loop(max_episodes=1)
    closing(late)
    run_episode(late, 0)
    assert not late.next_episode() and not late.may_finish()
    late_clock.now += STOP_WAIT_S
    assert late.may_finish() and late_log.said("error", "1 inserts unanswered after 10 s")
    late.insert_answered(None)
    assert late.counts["chunks_failed"] == 1


# --- a robot with N envs (core.loops.env_slot, ActorLoop.observe_batch)
# ----------------------------

class FakeBatchAgent(FakeAgent):
    """Acts on N rows at once; records each call's modes (one per row) and states seen."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: list[list[str]] = []
        self.rows: list[np.ndarray] = []

    def act(self, batch, state, mode):
        n = len(batch["state"])
        assert batch["state"].shape == (n, 3) and batch["is_first"].shape == (n,)
        self.calls.append(list(mode))
        self.rows.append(batch["state"].copy())
        return batch["state"][:, :2] * 0.1, None


def batch_row(env: int, t: int, last: bool = False) -> dict[str, np.ndarray]:
    """Env `env`'s observation t: its state says which env and step it is."""
    return dict(row(t, last), state=np.array([env, t, 0.0], np.float32))


class Envs:
    """N fake envs stepped together, env i with episodes of lengths[i] actions, restarted on
    their own (new ids from one counter), as a batched sim bridge does."""

    def __init__(self, lengths: list[int]) -> None:
        self.lengths = lengths
        self.next_id = 0
        self.ids = [self._new_id() for _ in lengths]
        self.t = [0] * len(lengths)

    def _new_id(self) -> int:
        self.next_id += 1
        return self.next_id

    def rows(self):
        return ([batch_row(i, t, t == n) for i, (t, n) in enumerate(zip(self.t, self.lengths))],
                list(self.ids), list(self.t))

    def advance(self) -> None:
        for i, n in enumerate(self.lengths):
            if self.t[i] == n:
                self.ids[i], self.t[i] = self._new_id(), 0
            else:
                self.t[i] += 1


def make_batch_loop(num_envs: int, **settings):
    agent, log, clock = FakeBatchAgent(), Log(), Clock()
    settings.setdefault("wait_for_weights", False)
    loop = ActorLoop(agent, SPEC, ActorSettings(**settings), log, clock, num_envs=num_envs)
    return loop, agent, log


def run_batches(loop, envs: Envs, batches: int):
    """Feed `batches` steps of every env: one env through observe(row), as the actor node does
    for a robot that waits for its reset, N through observe_batch; a BatchOut either way."""
    outs = []
    for _ in range(batches):
        rows, ids, steps = envs.rows()
        if len(rows) == 1:
            one = loop.observe(rows[0], ids[0], steps[0])
            outs.append(types.SimpleNamespace(
                actions=None if one.action is None else one.action[None], chunks=one.chunks,
                ended=[one.ended] if one.ended else []))
        else:
            outs.append(loop.observe_batch(rows, ids, steps))
        envs.advance()
    return outs


LENGTHS = {1: [4], 4: [4, 2, 3, 2]}  # actions per episode of each env


def expected_episodes(lengths: list[int], batches: int) -> tuple[list[tuple[int, int, int]], int]:
    """(episode id, env, rows) of every episode that ends within `batches` steps of Envs, and
    how many of those steps' rows were an episode's first."""
    envs, ended, firsts = Envs(lengths), [], 0
    for _ in range(batches):
        _, ids, steps = envs.rows()
        ended += [(ids[i], i, steps[i] + 1) for i, n in enumerate(lengths) if steps[i] == n]
        firsts += steps.count(0)
        envs.advance()
    return sorted(ended), firsts


@pytest.mark.parametrize("n", [1, 4])
def test_each_env_collects_its_own_episodes_with_its_own_ids(closing, n):
    loop, agent, _ = make_batch_loop(n)
    closing(loop)
    envs = Envs(LENGTHS[n])  # envs with shorter episodes restart more often, on their own
    outs = run_batches(loop, envs, 10)
    acting = [o for o in outs if o.actions is not None]
    assert all(o.actions.shape == (n, 2) for o in acting)
    assert len(agent.calls) == len(acting), "one forward pass per batch of n"
    if n > 1:
        assert len(acting) == 10
    chunks = [c for o in outs for c in o.chunks]
    ended = [e for o in outs for e in o.ended]
    episodes, firsts = expected_episodes(LENGTHS[n], 10)
    assert len(episodes) >= 2 * n and len({e[0] for e in episodes}) == len(episodes)
    assert sorted((c.episode_id, len(c.columns["reward"])) for c in chunks) == [
        (i, rows) for i, _, rows in episodes]
    env_of = {i: env for i, env, _ in episodes}
    for chunk in chunks:  # the rows of one env only, in order, with its own actions
        env = env_of[chunk.episode_id]
        np.testing.assert_array_equal(chunk.columns["state"][:, 0], env)
        np.testing.assert_array_equal(chunk.columns["state"][:, 1],
                                      np.arange(len(chunk.columns["reward"])))
        np.testing.assert_allclose(chunk.columns["action"][:-1, 0], 0.1 * env)
        np.testing.assert_array_equal(chunk.columns["action"][-1], [0.0, 0.0])
        assert chunk.final and chunk.index == 0 and chunk.mode == "train"
    assert sorted((e.episode_id, e.length) for e in ended) == [(i, r - 1) for i, _, r in episodes]
    assert loop.counts["train_episodes"] == len(episodes)
    assert loop.counts["chunks_sent"] == len(episodes)
    assert loop.counts["env_steps"] == 10 * n - firsts  # every row but the episodes' first


def test_eval_flags_are_per_env_and_one_pass_acts_in_both_modes(closing):
    loop, agent, _ = make_batch_loop(2, eval_interval=1, eval_episodes=1)
    closing(loop)
    envs = Envs([4, 2])
    outs = run_batches(loop, envs, 10)
    ended = [(e.episode_id, e.mode) for o in outs for e in o.ended]
    # each train episode that ends owes one eval episode: the next to start, in whichever env
    # (env 1's first, 2, makes env 1's next, 3, an eval one; env 0's 1 makes its own next, 4)
    assert ended == [(2, "train"), (1, "train"), (3, "eval"), (5, "train"), (4, "eval")]
    assert agent.calls[0] == ["train", "train"]
    assert agent.calls[3] == ["train", "eval"], "the rows of one pass in their own modes"
    assert agent.calls[6] == ["eval", "train"]
    assert {c.episode_id for o in outs for c in o.chunks} == {1, 2, 5}  # no eval episode
    assert loop.counts["eval_episodes"] == 2


def test_set_mode_changes_the_running_episodes_of_every_env(closing):
    loop, agent, _ = make_batch_loop(3)
    closing(loop)
    envs = Envs([3, 3, 3])
    run_batches(loop, envs, 2)
    assert loop.set_mode("eval")[0]
    run_batches(loop, envs, 2)
    # the fourth batch is every env's last observation: no env needs an action, none is asked
    assert agent.calls[:2] == [["train"] * 3] * 2 and agent.calls[2:] == [["eval"] * 3]


class WideBatchAgent(FakeBatchAgent):
    """Env i draws 1.5 + i in its first action dimension (beyond the bounds [-1, 1], as a wide
    Normal does), emits it clipped."""

    def act_drawn(self, batch, state, mode):
        drawn, state = self.act(batch, state, mode)
        drawn = drawn.copy()
        drawn[:, 0] = 1.5 + batch["state"][:, 0]
        return SPEC.clip_action(drawn), drawn, state


@pytest.mark.parametrize("n", [1, 4])
def test_the_episode_keeps_the_action_as_drawn_and_the_robot_gets_it_clipped(closing, n):
    loop = ActorLoop(WideBatchAgent(), SPEC, ActorSettings(wait_for_weights=False), Log(),
                     Clock(), num_envs=n)
    closing(loop)
    outs = run_batches(loop, Envs([3] * n), 4)
    np.testing.assert_array_equal(outs[0].actions[:, 0], np.ones(n, np.float32))
    chunks = sorted((c for o in outs for c in o.chunks), key=lambda c: c.episode_id)
    assert len(chunks) == n
    for env, chunk in enumerate(chunks):
        np.testing.assert_array_equal(chunk.columns["action"][:-1, 0], np.float32(1.5 + env))


def test_a_wrong_batch_or_a_row_out_of_order_is_refused_and_a_repeat_ignored(closing):
    loop, _, log = make_batch_loop(2)
    closing(loop)
    assert loop.observe_batch([batch_row(1, 0)] * 2, [1, 2], [0, 0], first=1) is None
    assert log.said("error", "a batch of 2 observations from env 1 for 2 envs")
    assert loop.observe_batch([batch_row(0, 0), batch_row(1, 3)], [1, 2], [0, 3]) is None
    assert loop.counts["bad_observations"] == 2
    envs = Envs([1, 3])
    run_batches(loop, envs, 2)  # env 0's episode 1 has ended
    rows = [batch_row(0, 1, last=True), batch_row(1, 2, last=True)]  # a reset mid-episode
    out = loop.observe_batch(rows, [1, 2], [1, 2])
    assert [e.episode_id for e in out.ended] == [2] and loop.counts["train_episodes"] == 2


class CountingAgent(FakeBatchAgent):
    """A recurrent fake: its state counts each row's steps since the episode's first (0 there);
    the action is [env, that count]. Takes a state of exactly its batch's rows."""

    def initial_state(self, n: int) -> dict[str, np.ndarray]:
        return {"count": np.full(n, -100.0, np.float32)}

    def act_drawn(self, batch, state, mode):
        n = len(batch["state"])
        self.calls.append(list(mode))
        assert state is not None and state["count"].shape == (n,)
        count = np.where(batch["is_first"], 0.0, state["count"] + 1).astype(np.float32)
        action = np.stack([batch["state"][:, 0], count], 1).astype(np.float32)
        return action, action, {"count": count}


def test_envs_in_groups_act_on_their_own_rows_of_the_state(closing):
    """A robot that steps 4 envs in 2 groups sends each group's rows apart (first_env 0, 2):
    one pass per group, each env's recurrent state carried by its own row."""
    agent = CountingAgent()
    loop = ActorLoop(agent, SPEC, ActorSettings(wait_for_weights=False), Log(), Clock(),
                     num_envs=4)
    closing(loop)
    envs = Envs([3, 2, 4, 3])
    outs = []
    for _ in range(7):
        rows, ids, steps = envs.rows()
        for first in (0, 2):
            outs.append(loop.observe_batch(rows[first:first + 2], ids[first:first + 2],
                                           steps[first:first + 2], first))
        envs.advance()
    assert all(o is not None and o.actions.shape == (2, 2) for o in outs)
    assert len(agent.calls) == 14 and all(len(c) == 2 for c in agent.calls)
    assert loop.state["count"].shape == (4,)
    chunks = [c for o in outs for c in o.chunks]
    assert len(chunks) >= 5 and {int(c.columns["state"][0, 0]) for c in chunks} == {0, 1, 2, 3}
    for chunk in chunks:  # every env's actions count its own steps: its state row alone
        env = int(chunk.columns["state"][0, 0])
        np.testing.assert_array_equal(chunk.columns["state"][:, 0], env)
        np.testing.assert_array_equal(chunk.columns["action"][:-1, 0], env)
        np.testing.assert_array_equal(chunk.columns["action"][:-1, 1],
                                      np.arange(len(chunk.columns["reward"]) - 1))
    assert loop.observe_batch(*[x[2:] for x in envs.rows()], first=3) is None, "past env 3"


def test_the_episode_report_says_each_episode_and_the_rate_each_period():
    from myoe_agent.core.loops.episode_report import EpisodeReport

    clock = Clock()
    report = EpisodeReport(clock, period_s=30.0)
    loop, _, _, _ = make_loop()
    ended = run_episode(loop, episode_id=4, success_at=2)[-1].ended
    assert report.episode(ended) == ("episode 4 (train) | 4 steps | return 4.00 | success True "
                                     "| policy v0 | 1 train, 0 eval episodes")
    assert report.rate(0, 0) is None, "the first call starts the clock"
    clock.now += 10
    assert report.rate(40, 1) is None
    clock.now += 30
    assert report.rate(400, 5) == ("10.0 env steps/s, 5 episodes in the last 40 s (400 env "
                                   "steps in all)")
    loop.close()
