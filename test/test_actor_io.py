"""An actor of a sim bridge of one env, of four, and of four in 2 groups, over real DDS, with
the replay server (one flow in the actor for all three): the replay receives complete episodes
with distinct ids from every env, each with its own goal; the actor answers every observation
but an episode's last (one env: it resets the robot instead) or every ObservationBatch (of the
whole batch, or of a group) with one ActionBatch (one forward pass), and nothing goes over the
other kind's topics. The actor learns N from the bridge's get_spec."""

from __future__ import annotations

import numpy as np
import pytest
from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from rclpy.parameter import Parameter

from myoe_agent.nodes.actor import ActorNode
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_robot_interface import qos

EPISODE_STEPS = 8  # 9 rows an episode
EPISODES = 8  # a multiple of every case's envs per batch: a batch's episodes end together


def overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


@pytest.mark.timeout(240)
@pytest.mark.parametrize("num_envs, groups", [(1, 1), (4, 1), (4, 2)])
def test_an_actor_sends_each_envs_episodes_and_answers_each_step_once(
        ros_mt, tmp_path, capfd, num_envs, groups):
    from myoe_sim_bridge.sim_bridge_node import SimBridgeNode

    ros = ros_mt
    size = num_envs // groups  # the rows of one batch
    ros.add(SimBridgeNode(context=ros.context, parameter_overrides=overrides(
        robot="pointmass", task="reach", seed=1, max_episode_steps=EPISODE_STEPS,
        num_envs=num_envs, groups=groups)))
    replay = ros.add(ReplayServerNode(context=ros.context, parameter_overrides=overrides(
        directory=str(tmp_path / "replay"), samples_per_insert=0.0)))
    ros.spin_until(lambda: replay.service is not None, 30, "the replay server's spec")
    inserted = []
    insert = replay.service.insert

    def recording_insert(chunk):
        result = insert(chunk)
        inserted.append((chunk, result.accepted))
        return result

    replay.service.insert = recording_insert
    watcher = ros.node("watcher")
    seen: dict[str, list] = {"observation_batch": [], "action_batch": [], "observation": [],
                             "action": []}
    for topic, kind in (("observation_batch", ObservationBatch), ("action_batch", ActionBatch),
                        ("observation", Observation), ("action", Action)):
        watcher.create_subscription(kind, topic, seen[topic].append, qos.STEPS)
    actor = ros.add(ActorNode(context=ros.context, parameter_overrides=overrides(
        preset="tiny", wait_for_weights=False, hold_for_learner="false",
        max_episodes=EPISODES)))
    ros.spin_until(lambda: actor.finished.done(), 180, f"{EPISODES} episodes of {num_envs} envs")
    assert actor.finished.result() is True and actor.loop.num_envs == num_envs
    ros.spin_until(lambda: len(inserted) >= EPISODES, 10, "the inserts")

    episodes = {chunk.episode_id: chunk for chunk, accepted in inserted if accepted}
    assert len(inserted) == len(episodes) == EPISODES, "every episode once, ids distinct"
    for chunk in episodes.values():  # complete: first to last, every step answered
        columns = chunk.columns
        assert chunk.is_final and chunk.chunk_index == 0
        assert len(columns["reward"]) == EPISODE_STEPS + 1
        assert columns["is_first"][0] and columns["is_last"][-1]
        assert not columns["is_first"][1:].any() and not columns["is_last"][:-1].any()
        assert len({tuple(g) for g in columns["goal"]}) == 1  # one goal per episode
    # what the bridge published and the actor answered, as (first env, [(episode, step)])
    if num_envs == 1:
        published = [(0, [o]) for o in seen["observation"]]
        replies = [(0, [(a.episode_id, a.step)]) for a in seen["action"]]
        other = seen["observation_batch"] + seen["action_batch"]
    else:
        published = [(b.first_env, list(b.observations)) for b in seen["observation_batch"]]
        replies = [(b.first_env, [(a.episode_id, a.step) for a in b.actions])
                   for b in seen["action_batch"]]
        other = seen["observation"] + seen["action"]
    # which env each episode ran in
    env_of = {o.episode_id: first + i for first, obs in published for i, o in enumerate(obs)}
    assert {env_of[e] for e in episodes} == set(range(num_envs)), "episodes from every env"
    goals = {e: tuple(np.round(c.columns["goal"][0], 6)) for e, c in episodes.items()}
    assert len(set(goals.values())) == EPISODES, "each episode its own goal"

    # one answer per observation (batch), row by row: with one env none for an episode's last
    # observation, which the actor answers with a reset; a batch is answered whatever it holds
    ros.spin_for(0.5)
    observed = [(first, [(o.episode_id, o.step) for o in obs]) for first, obs in published
                if num_envs > 1 or not obs[0].is_last]
    assert all(len(keys) == size for _, keys in observed + replies)
    assert {first for first, _ in observed} == set(range(0, num_envs, size))
    assert replies == observed[:len(replies)] and len(observed) - len(replies) <= groups
    assert other == []
    assert actor.counts["env_steps"] >= EPISODES * EPISODE_STEPS
    assert actor.counts["bad_observations"] == 0
    said = capfd.readouterr().err  # the actor's own log: one line per finished episode
    for episode_id in episodes:
        assert f"episode {episode_id} (train) | {EPISODE_STEPS} steps | return " in said
