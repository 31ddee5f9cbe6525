"""The train ratio's insert side over real DDS: a simulated actor waits before its next reset
while the learner lags the replay's ratio, and goes on when the learner samples again; an actor
of a robot with a control rate is never held. The test plays the learner: it samples the replay
service directly (or not at all, for a learner that has stopped). And an actor waits for the
learner's first (pretrained) weights before its first episode."""

from __future__ import annotations

import dataclasses

import pytest
from rclpy.parameter import Parameter

from myoe_agent.nodes.actor import ActorNode
from myoe_agent.nodes.ratio_hold import holds_for_learner
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_robot_interface.spec import RobotSpec

EPISODE_STEPS = 20  # 21 rows an episode
RATIO = dict(samples_per_insert=4.0, min_size_to_sample=1, error_buffer=16.0,
             # answer within 50 ms: every node of this test shares one executor's workers
             max_sample_wait_s=0.05)


def overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def graph(ros, tmp_path, control_rate_hz: float = 0.0, wait_for_weights: bool = False):
    from myoe_sim_bridge.sim_bridge_node import SimBridgeNode

    bridge = ros.add(SimBridgeNode(context=ros.context, parameter_overrides=overrides(
        robot="pointmass", task="reach", seed=1, max_episode_steps=EPISODE_STEPS)))
    # what a driver's spec says; the actor decides from the spec alone whether it may be held
    bridge.spec = dataclasses.replace(bridge.spec, control_rate_hz=control_rate_hz)
    replay = ros.add(ReplayServerNode(context=ros.context, parameter_overrides=overrides(
        directory=str(tmp_path / "replay"), **RATIO)))
    # no learner here: the actor runs its own initial weights unless told to wait
    actor = ros.add(ActorNode(context=ros.context, parameter_overrides=overrides(
        preset="tiny", wait_for_weights=wait_for_weights)))
    return replay, actor


def stats(actor) -> dict[str, float]:
    from myoe_msgs.srv import Stats

    answer = actor.on_stats(Stats.Request(), Stats.Response())
    return dict(zip(answer.keys, answer.values))


def train_episodes(actor) -> int:
    return actor.counts["train_episodes"] if actor.ready else 0


@pytest.mark.timeout(240)
def test_a_simulated_actor_waits_for_a_stopped_learner_and_goes_on_when_it_resumes(
        ros_mt, tmp_path):
    ros = ros_mt
    replay, actor = graph(ros, tmp_path)
    ros.spin_until(lambda: train_episodes(actor) >= 1 and stats(actor)["held_now"], 120,
                   "the actor to finish an episode and be held")
    # the learner owes 4 x 21 rows, far beyond the buffer: nothing moves while it is stopped
    steps = actor.counts["env_steps"]
    ros.spin_for(3.0)
    assert actor.counts["env_steps"] == steps, "the actor ran on while the learner was stopped"
    assert stats(actor)["held_now"] == 1.0 and stats(actor)["held_s"] >= 2.5
    assert replay.service.stats()["insert_waits"] >= 1

    # the learner resumes: batches of 16 rows until it is within the buffer again
    while replay.service.limiter.lag() > 16.0:
        assert replay.service.sample("main", 2, 8).ready
    ros.spin_until(lambda: actor.counts["env_steps"] > steps, 60,
                   "the released actor to step again")
    after = stats(actor)
    assert after["holds"] >= 1 and after["held_s"] >= 2.5 and after["held_now"] == 0.0
    assert actor.counts["chunks_refused"] == 0 and actor.counts["chunks_failed"] == 0


@pytest.mark.timeout(240)
def test_an_actor_of_a_robot_with_a_control_rate_is_never_held(ros_mt, tmp_path):
    ros = ros_mt
    replay, actor = graph(ros, tmp_path, control_rate_hz=10.0)
    ros.spin_until(lambda: train_episodes(actor) >= 4, 180,
                   "four episodes with no learner at all")
    ros.spin_until(lambda: replay.service.stats()["inserted_episodes"] >= 4, 30,
                   "the replay server to store them")
    assert replay.service.limiter.lag() > 4 * 16.0, "the learner would owe the ratio plenty"
    assert stats(actor)["holds"] == 0 and stats(actor)["held_s"] == 0.0
    assert replay.service.stats()["insert_waits"] == 0, "the actor asked to be held"


def test_the_hold_setting_follows_the_robot_kind_unless_given():
    sim = RobotSpec("pointmass", "reach", 4, 2, (-1.0, -1.0), (1.0, 1.0))
    robot = dataclasses.replace(sim, control_rate_hz=10.0)
    assert holds_for_learner("auto", sim) and not holds_for_learner("auto", robot)
    assert holds_for_learner("true", robot) and not holds_for_learner("false", sim)
    with pytest.raises(ValueError, match="hold_for_learner"):
        holds_for_learner("sometimes", sim)


@pytest.mark.timeout(240)
def test_an_actor_waits_for_the_first_weights_then_acts_with_them(ros_mt, tmp_path):
    from myoe_msgs.msg import PolicyWeights
    from rclpy.node import Node

    from myoe_agent.core.conf.config import load_config
    from myoe_agent.core.runtime import weights_codec
    from myoe_agent.core.runtime.agent import Agent
    from myoe_robot_interface import qos

    ros = ros_mt
    replay, actor = graph(ros, tmp_path, wait_for_weights=True)
    ros.spin_until(lambda: actor.ready, 60, "the actor to set up")
    ros.spin_for(3.0)
    assert actor.counts["env_steps"] == 0 and actor.policy_version == 0, \
        "the actor started an episode without the learner's weights"

    # what the learner publishes after pretraining
    agent = Agent(load_config("tiny", "myoe"), actor.spec, seed=7)
    payload, digest = weights_codec.encode(agent.acting_weights())
    publisher = ros.add(Node("weights_source", context=ros.context))
    pub = publisher.create_publisher(PolicyWeights, "/policy_weights", qos.LATCHED)
    pub.publish(PolicyWeights(version=4, learner_step=30, config_hash=agent.config_hash,
                              checksum=digest, format=weights_codec.FORMAT, payload=payload))
    ros.spin_until(lambda: actor.counts["env_steps"] >= 5, 60,
                   "the actor to start once the weights came")
    assert actor.policy_version == 4 and actor.counts["weights_applied"] == 1
    mine = actor.agent.acting_weights()
    for name, tensor in agent.acting_weights().items():
        assert (mine[name] == tensor).all(), name


def test_what_asks_while_a_hold_is_on_goes_with_it(ros):
    """Two groups of a robot that steps in groups both wait for one allowance: neither answer
    is lost (each runs once), and none runs before the replay allows."""
    from myoe_msgs.srv import MayInsert

    from myoe_agent.nodes.ratio_hold import RatioHold

    answers = [False, False, True]  # refuse twice, then allow

    def may_insert(request, response):
        response.allowed = answers.pop(0) if answers else True
        response.message = "" if response.allowed else "the learner lags"
        return response

    server = ros.node("replay_stand_in")
    server.create_service(MayInsert, "may_insert", may_insert)
    hold = RatioHold(ros.node("actor_side"), "may_insert", lambda: 0)
    ran: list[str] = []
    hold.wait_then(lambda: ran.append("group 0"))
    hold.wait_then(lambda: ran.append("group 2"))
    assert hold.waiting and not ran
    ros.spin_until(lambda: len(ran) == 2, 10, "both groups released")
    assert ran == ["group 0", "group 2"] and not answers and not hold.waiting
    assert hold.counts["holds"] == 1
    ros.spin_for(0.3)
    assert ran == ["group 0", "group 2"], "each ran once"
