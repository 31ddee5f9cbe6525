"""The learning graph over real DDS: sim bridge + actor + replay server + learner (tiny preset)
run a few hundred steps in this process. The actor's policy version rises as the learner
publishes; episodes reach the replay server with correct flags and labels; a restarted learner
resumes from its checkpoint with its step counter; a restarted replay server has the same
contents. The demo bootstrap runs through it: the learner pretrains on the replay's demos
before its first weights (the actor waits for them) and mixes demo sequences into its main
batches."""

from __future__ import annotations

import time

import numpy as np
import pytest
import rclpy
from rclpy.parameter import Parameter

from myoe_agent.core.data import labels
from myoe_agent.nodes.actor import ActorNode
from myoe_agent.nodes.learner import LearnerNode
from myoe_agent.nodes.replay_server import ReplayServerNode
from myoe_lab.expert_demos import prepare_demos

pytestmark = pytest.mark.slow

EPISODE_STEPS = 40
# the tiny preset imagines from all B*T replayed states; 64 of them (as the cpu preset) make an
# update ~3x faster, and the graph's mechanics, not the learning, are under test here
AGENT_CONFIG = ('{"behaviour.imag_starts": 64, "runtime.pretrain_updates": 12, '
                '"runtime.demo_fraction": 0.25, "runtime.train_ratio": 8.0}')


def overrides(**values) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in values.items()]


def make_bridge(ros):
    from myoe_sim_bridge.sim_bridge_node import SimBridgeNode

    return ros.add(SimBridgeNode(context=ros.context, parameter_overrides=overrides(
        robot="pointmass", task="reach", seed=1, max_episode_steps=EPISODE_STEPS)))


def make_replay(ros, directory, demos):
    return ros.add(ReplayServerNode(context=ros.context, parameter_overrides=overrides(
        directory=str(directory), demo_paths=[str(demos)], min_size_to_sample=64,
        samples_per_insert=8.0, error_buffer=2048.0,
        # a rate-limited sample answers "not ready" at once instead of holding one of the
        # shared executor's workers for up to a second: with every node in this one process,
        # rclpy's MultiThreadedExecutor busy-spins on pending tasks while its workers are held
        max_sample_wait_s=0.05)))


def make_learner(ros, run_dir, max_updates=0, publish_every=5):
    return ros.add(LearnerNode(context=ros.context, parameter_overrides=overrides(
        preset="tiny", config_overrides=AGENT_CONFIG, run_dir=str(run_dir),
        publish_every=publish_every, log_every_s=2.0, checkpoint_every_s=3600.0,
        max_updates=max_updates, tensorboard=False)))


def actor_counts(actor):
    return dict(actor.counts, policy_version=actor.policy_version)


@pytest.fixture(scope="module")
def demos(tmp_path_factory):
    return prepare_demos("pointmass", "reach", tmp_path_factory.mktemp("demos"), count=5,
                         seed=0, max_episode_steps=EPISODE_STEPS)


def test_graph_learns_in_the_loop_and_restarts(ros_mt, tmp_path, demos):
    ros = ros_mt
    make_bridge(ros)
    replay = make_replay(ros, tmp_path / "replay", demos)
    learner = make_learner(ros, tmp_path / "learner")
    actor = ros.add(ActorNode(context=ros.context, parameter_overrides=overrides(
        preset="tiny", config_overrides=AGENT_CONFIG, eval_interval=3, eval_episodes=1)))

    ros.spin_until(lambda: actor.ready and actor.counts["env_steps"] >= 300, 240,
                   "the actor to take 300 env steps")
    ros.spin_until(lambda: actor.policy_version >= 3, 120,
                   "the actor to apply three weight publications")
    counts = actor_counts(actor)
    assert counts["weights_refused"] == 0 and counts["bad_observations"] == 0
    assert counts["chunks_refused"] == 0 and counts["chunks_failed"] == 0
    assert counts["eval_episodes"] >= 1, "an evaluation round ran"
    assert learner.agent.step > 0
    # pretraining on the demos came first, then main batches with 2 of 8 demo sequences each
    assert learner.counters["pretrain_updates"] == 12
    online = learner.agent.step - 12
    assert online > 0 and learner.counters["demo_sequences"] >= 2 * (online - 1)
    assert replay.service.stats()["expert_samples"] >= 12 + online - 1

    # Episodes in the replay server: whole, flags right, labels as core.data.labels computes them.
    ros.spin_until(lambda: replay.service.stats()["episodes"] >= 5 + 3, 60,
                   "the replay server to hold the actor's episodes")
    main = replay.service.tables["main"]
    stored = [main.episode(k) for k in main.keys()]
    stored = [e for e in stored if not e["is_expert"][0]]
    assert stored, "the replay server holds none of the actor's episodes"
    for episode in stored:
        assert episode["is_first"][0] and not episode["is_first"][1:].any()
        assert episode["is_last"][-1] and not episode["is_last"][:-1].any()
        assert len(episode["reward"]) == EPISODE_STEPS + 1 or episode["is_terminal"][-1]
        expected = labels.label_episode({k: episode[k] for k in episode if k not in (
            "rho", "has_succeeded", "is_expert")}, is_expert=False)
        np.testing.assert_array_equal(episode["rho"], expected["rho"])
        np.testing.assert_array_equal(episode["has_succeeded"], expected["has_succeeded"])
    before = replay.service.stats()

    # Restart the learner: it resumes from its checkpoint with its step counter.
    learner.stop()
    step = learner.agent.step
    ros.executor.remove_node(learner)
    ros.nodes.remove(learner)
    learner.destroy_node()
    learner = make_learner(ros, tmp_path / "learner")
    ros.spin_until(lambda: learner.agent is not None, 60, "the new learner to set up")
    assert learner.agent.step == step, "the restarted learner lost its step counter"
    version = actor.policy_version
    ros.spin_until(lambda: learner.agent.step > step + 5, 120, "the resumed learner to train")
    ros.spin_until(lambda: actor.policy_version > version, 180,
                   "the actor to take weights from the resumed learner")

    # Restart the replay server on the same directory: the same contents.
    ros.executor.remove_node(replay)
    ros.nodes.remove(replay)
    time.sleep(0.5)  # a sample handler still running in a worker answers before the node goes
    replay.destroy_node()
    replay = make_replay(ros, tmp_path / "replay", demos)
    ros.spin_until(lambda: replay.service is not None, 60, "the new replay server")
    after = replay.service.stats()
    assert after["episodes"] >= before["episodes"]
    assert after["expert_episodes"] == before["expert_episodes"] == 5


def test_a_shutdown_under_the_training_thread_still_checkpoints(ros, tmp_path, demos):
    """Ctrl-C: rclpy's signal handler shuts the context down while the learner's training
    thread is still publishing weights and sampling. That is a shutdown, not a failure: the
    thread ends, the node is not failed, and its last update is checkpointed. (Before, the
    next publish raised, the learner logged "training stopped" and the final checkpoint was
    lost; it happened in 2 of 56 sweep runs.)"""
    make_bridge(ros)
    make_replay(ros, tmp_path / "replay", demos)
    learner = make_learner(ros, tmp_path / "learner", publish_every=1)
    ros.spin_until(lambda: learner.agent is not None and learner.agent.step >= 3, 120,
                   "three learner updates")
    rclpy.shutdown(context=ros.context)  # what the SIGINT handler does
    learner._thread.join(timeout=60)
    assert not learner._thread.is_alive(), "the training thread did not end"
    assert learner.failed is None, learner.failed
    latest = learner.checkpoints.latest()
    assert latest is not None and latest.name == f"ckpt-{learner.agent.step:09d}"
