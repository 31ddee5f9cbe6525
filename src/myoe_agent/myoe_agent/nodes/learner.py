"""Learner node (`ros2 run myoe_agent learner`): samples batches from the replay server, trains
the agent, publishes acting weights (transient local) every N updates, checkpoints periodically
and on SIGINT/SIGTERM, and resumes from the latest checkpoint of its run directory.

With the demo bootstrap (config runtime.pretrain_updates, runtime.demo_fraction) a run starts
with a pretraining phase on demo-only batches (the replay's "expert" table) and publishes its
first weights after it (actors wait for them); every main batch then carries demo sequences.

The training is core.loops.learner_loop's; this node declares the parameters, samples over DDS,
publishes the weights and serves stats. Training runs in a thread of its own; the executor keeps
serving ROS meanwhile. The batches of the next `prefetch_depth` updates are sampled in another
thread while one update trains (core.runtime.prefetch; 0: sampled between updates).
  cli  replay/sample, replay/stats        pub  policy_weights (myoe_msgs/PolicyWeights)
  cli  get_spec (the robot, or spec_file) srv  learner/stats (myoe_msgs/Stats)
"""

from __future__ import annotations

import json
import sys
import threading
from pathlib import Path

import rclpy
from myoe_msgs.msg import PolicyWeights
from myoe_msgs.srv import Sample, Stats
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from myoe_agent import tensor_conversions
from myoe_agent.core.conf.train_ratio import TrainRatioMismatch
from myoe_agent.core.loops.learner_loop import (
    LearnerLoop,
    LearnerSettings,
    ResumeError,
    open_agent,
)
from myoe_agent.core.runtime import weights_codec
from myoe_agent.core.runtime.agent_choice import AgentChoice, make_agent
from myoe_agent.nodes.thread_call import call_from_thread
from myoe_robot_interface import params, qos
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.spec import RobotSpec


class LearnerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("learner", **kwargs)
        self.agent_choice = declare_settings(self, AgentChoice)
        self.settings = s = declare_settings(self, LearnerSettings)
        self.finished = Future()
        self.failed: str | None = None
        self.loop: LearnerLoop | None = None
        self._thread: threading.Thread | None = None
        self.replay_stats: dict[str, float] = {}
        group = ReentrantCallbackGroup()
        self.cli_sample = self.create_client(Sample, f"{s.replay_namespace}/sample",
                                             callback_group=group)
        self.cli_stats = self.create_client(Stats, f"{s.replay_namespace}/stats",
                                            callback_group=group)
        self.pub_weights = self.create_publisher(PolicyWeights, "policy_weights", qos.LATCHED)
        self.srv_stats = self.create_service(Stats, "learner/stats", self.on_stats)
        if s.spec_file:
            spec = RobotSpec.from_dict(json.loads(Path(s.spec_file).read_text()))
            self._spec_timer = self.create_timer(0.01, lambda: self._setup_once(spec))
        else:
            self.spec_waiter = params.SpecWaiter(self, s.spec_service, self.setup,
                                                 callback_group=group)

    # what tests and tools read: the loop's agent, counters and checkpoints
    agent = property(lambda self: self.loop.agent if self.loop else None)
    counters = property(lambda self: self.loop.counters)
    checkpoints = property(lambda self: self.loop.checkpoints)

    def _setup_once(self, spec: RobotSpec) -> None:
        self.destroy_timer(self._spec_timer)
        self.setup(spec)

    def setup(self, spec: RobotSpec) -> None:
        """Build or resume the agent, publish its weights, start the training thread."""
        fresh = make_agent(self.agent_choice, spec)
        try:
            agent = open_agent(fresh, self.settings.run_dir, self.settings.keep_checkpoints, spec,
                               self.agent_choice.device, self.get_logger())
        except ResumeError as err:
            self.fail(str(err))
            return
        self.loop = LearnerLoop(agent, self.settings, self.sample, self.publish_weights,
                                self.get_logger(), replay_stats=self.ask_replay_stats,
                                shut_down=lambda: not rclpy.ok(context=self.context))
        self.loop.start()
        self._thread = threading.Thread(target=self.train, name="train", daemon=True)
        self._thread.start()

    def fail(self, message: str) -> None:
        self.get_logger().fatal(message)
        self.failed = message
        if not self.finished.done():
            self.finished.set_result(False)

    def train(self) -> None:
        try:
            self.loop.run()
        except TrainRatioMismatch:  # a refusal before training, said by fail(): no traceback
            self.fail(self.loop.failed)
            return
        except Exception as err:  # raised again: a dead training thread must be loud
            self.fail(self.loop.failed or f"training stopped: {type(err).__name__}: {err}")
            raise
        if not self.finished.done():
            self.finished.set_result(True)

    def sample(self, table: str, batch_size: int, wait: float, cancel: threading.Event):
        """(a batch of `table`'s sequences of the agent's length, "") or (None, why not);
        a miss of "main" or "expert" pauses 0.2 s (or until `cancel`)."""
        request = Sample.Request(table=table, batch_size=batch_size,
                                 sequence_length=self.loop.agent.sequence_length, timeout_s=wait)
        answer = call_from_thread(self.cli_sample, request, wait + 30.0, cancel,
                                  self.loop.stopping)
        if answer is None or not answer.ready:
            if table == "main" and not cancel.is_set():
                self.loop.counters["not_ready"] += 1
            if table != "positive":
                cancel.wait(0.2)
            return None, answer.message if answer is not None else "no answer"
        return tensor_conversions.tensors_to_arrays(answer.batch.tensors), ""

    def publish_weights(self, out) -> None:
        """The loop's weights sink: one core.loops.learner_loop.WeightsOut as a message."""
        msg = PolicyWeights(version=out.version, learner_step=out.learner_step,
                            config_hash=out.config_hash, checksum=out.checksum,
                            format=weights_codec.FORMAT, payload=out.payload)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_weights.publish(msg)

    def ask_replay_stats(self) -> dict[str, float]:
        """The replay's last stats, and a request for the next (answered in the executor)."""
        if self.cli_stats.service_is_ready():
            self.cli_stats.call_async(Stats.Request()).add_done_callback(
                lambda f: self.replay_stats.update(zip(f.result().keys, f.result().values))
                if f.result() else None)
        return self.replay_stats

    def stop(self) -> None:
        """Finish the current update, then checkpoint (done by the training thread)."""
        if self.loop is not None:
            self.loop.stop_event.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
            self.loop.close()

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        stats = self.loop.stats() if self.loop else LearnerLoop.idle_stats()
        response.keys, response.values = list(stats), [float(v) for v in stats.values()]
        return response


def main(args=None) -> int:
    # training has a thread of its own; one executor thread serves ROS (rclpy's
    # MultiThreadedExecutor busy-spins on pending tasks and took the GIL from training).
    # destroy_node stops training and checkpoints before the failure is read.
    return run_node(LearnerNode, name="learner", executor=SingleThreadedExecutor,
                    until=lambda node: node.finished, failure=lambda node: node.failed,
                    args=args)


if __name__ == "__main__":
    sys.exit(main())
