"""Learner node (`ros2 run myoe_agent learner`): samples batches from the replay server, trains
the agent, publishes acting weights (transient local) every N updates, checkpoints periodically
and on SIGINT/SIGTERM, and resumes from the latest checkpoint of its run directory.

With the demo bootstrap (config runtime.pretrain_updates, runtime.demo_fraction) a run starts
with a pretraining phase on demo-only batches (the replay's "expert" table) and publishes its
first weights after it (actors wait for them); every main batch then carries demo sequences.

Training runs in a thread of its own; the executor keeps serving ROS meanwhile. The batches of
the next `prefetch_depth` updates are sampled in another thread while one update trains
(core.prefetch; 0: sampled between updates), so the learner does not wait for DDS.
  cli  replay/sample, replay/stats        pub  policy_weights (myoe_msgs/PolicyWeights)
  cli  get_spec (the robot, or spec_file) srv  learner/stats (myoe_msgs/Stats)
"""

from __future__ import annotations

import json
import sys
import threading
import time
from pathlib import Path

import rclpy
from myoe_msgs.msg import PolicyWeights
from myoe_msgs.srv import Sample, Stats
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from myoe_agent import tensor_conversions
from myoe_agent.core import weights_codec
from myoe_agent.core.checkpoint_dir import CheckpointDir
from myoe_agent.core.demo_mix import demo_rows
from myoe_agent.core.metrics_log import MetricsLog, RateMeter, format_duration
from myoe_agent.core.prefetch import Prefetcher
from myoe_agent.core.update_batches import NoDemos, ReplayBatches
from myoe_agent.nodes import agent_setup
from myoe_robot_interface import params, qos
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.spec import RobotSpec


class LearnerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("learner", **kwargs)
        self.agent_params = agent_setup.declare_agent_params(self)
        self.run_dir = Path(params.declare(self, "run_dir", "runs/default", "checkpoints, "
                                           "metrics.csv and TensorBoard logs go here"))
        self.publish_every = params.declare(self, "publish_every", 20, "publish weights "
                                            "every this many updates")
        self.checkpoint_every_s = params.declare(self, "checkpoint_every_s", 300.0, "seconds "
                                                 "between periodic checkpoints")
        self.keep_checkpoints = params.declare(self, "keep_checkpoints", 2, "checkpoints kept")
        self.max_updates = params.declare(self, "max_updates", 0, "stop after this many "
                                          "updates (0: until shut down); sets the ETA")
        self.use_positive = params.declare(self, "use_positive_table", True, "one update on a "
                                           "batch of the positive table per step (reference)")
        self.prefetch_depth = params.declare(self, "prefetch_depth", 2, "updates whose batches "
                                             "are sampled while one trains (0: sampled between "
                                             "updates); each prefetched main batch counts "
                                             "against the replay's train ratio when sampled")
        if self.prefetch_depth < 0:
            raise ValueError(f"prefetch_depth must be >= 0, got {self.prefetch_depth}")
        self.log_every_s = params.declare(self, "log_every_s", 10.0, "seconds between "
                                          "progress lines and metric rows")
        self.tensorboard = params.declare(self, "tensorboard", True, "write TensorBoard logs")
        spec_file = params.declare(self, "spec_file", "", "RobotSpec JSON instead of asking "
                                   "the robot's get_spec")
        spec_service = params.declare(self, "spec_service", "get_spec", "robot get_spec srv")
        replay = params.declare(self, "replay_namespace", "/replay", "replay server services")

        self.finished = Future()
        self.failed: str | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.agent = None
        self.version = 0
        self.counters = {"updates": 0, "skipped_updates": 0, "not_ready": 0,
                         "pretrain_updates": 0, "demo_sequences": 0, "batch_wait_s": 0.0,
                         "train_s": 0.0}
        self.replay_stats: dict[str, float] = {}
        group = ReentrantCallbackGroup()
        self.cli_sample = self.create_client(Sample, f"{replay}/sample", callback_group=group)
        self.cli_stats = self.create_client(Stats, f"{replay}/stats", callback_group=group)
        self.pub_weights = self.create_publisher(PolicyWeights, "policy_weights", qos.LATCHED)
        self.srv_stats = self.create_service(Stats, "learner/stats", self.on_stats)
        if spec_file:
            spec = RobotSpec.from_dict(json.loads(Path(spec_file).read_text()))
            self._spec_timer = self.create_timer(0.01, lambda: self._setup_once(spec))
        else:
            self.spec_waiter = params.SpecWaiter(self, spec_service, self.setup,
                                                 callback_group=group)

    def _setup_once(self, spec: RobotSpec) -> None:
        self.destroy_timer(self._spec_timer)
        self.setup(spec)

    def setup(self, spec: RobotSpec) -> None:
        """Build or resume the agent, publish its weights, start the training thread."""
        self.checkpoints = CheckpointDir(self.run_dir / "checkpoints", self.keep_checkpoints)
        fresh = agent_setup.make_agent(self.agent_params, spec)
        latest = self.checkpoints.latest()
        if latest is None:
            self.agent = fresh
            self.get_logger().info(f"new run in {self.run_dir}")
        else:
            from myoe_agent.core.agent import Agent
            try:
                self.agent = Agent.load_checkpoint(latest, spec,
                                                   device=self.agent_params["device"])
            except ValueError as err:
                self.fail(f"cannot resume from {latest}: {err}")
                return
            if self.agent.config_hash != fresh.config_hash:
                self.fail(f"the checkpoint {latest} was made with another config "
                          f"({self.agent.config_hash[:12]}) than this learner's "
                          f"({fresh.config_hash[:12]}); use another run_dir or the same preset")
                return
            self.get_logger().info(f"resumed from {latest} at update {self.agent.step}")
        counts = self.agent.parameter_counts()
        self.get_logger().info("parameters: " + ", ".join(f"{k} {v:,}" for k, v in counts.items()))
        self.get_logger().info(f"precision: {self.agent.autocast_reason}")
        self.metrics = MetricsLog(self.run_dir, tensorboard=self.tensorboard)
        if not self.pretraining_left():  # else the first weights come after pretraining
            self.publish_weights()
        self._thread = threading.Thread(target=self.train_loop, name="train", daemon=True)
        self._thread.start()

    def fail(self, message: str) -> None:
        self.get_logger().fatal(message)
        self.failed = message
        if not self.finished.done():
            self.finished.set_result(False)

    # --- training ----------------------------------------------------------------------------

    def pretraining_left(self) -> int:
        """Pretraining updates still to do (a run resumed in the middle of them goes on)."""
        return max(self.agent.config.runtime.pretrain_updates - self.agent.step, 0)

    def stopping(self) -> bool:
        """Told to stop, or the context is shut down (Ctrl-C reaches rclpy before the node)."""
        return self._stop.is_set() or not self.context.ok()

    def prefetcher(self, fetch, phase: str) -> Prefetcher:
        """Batches fetched ahead by `fetch` (ReplayBatches.demos or .update) for one phase."""
        return Prefetcher(fetch, self.prefetch_depth, name=f"prefetch-{phase}")

    def replay_batches(self) -> ReplayBatches:
        runtime = self.agent.config.runtime
        return ReplayBatches(
            self.sample, self.agent.batch_size,
            demo_rows(self.agent.batch_size, runtime.demo_fraction), self.use_positive,
            lambda why: self.get_logger().warning(f"no demo sequences in main batches: {why}"))

    def pretrain(self) -> None:
        """The demo bootstrap's first phase: updates on demo-only batches, then the first
        weights. Without demos in the replay it says so and goes on to online training."""
        total = self.agent.config.runtime.pretrain_updates
        rate, last_log = RateMeter(), time.monotonic()
        rate.update(self.agent.step, last_log)
        log = MetricsLog(self.run_dir, name="pretrain", tensorboard=False)  # own columns
        self.get_logger().info(f"pretraining on the demonstrations: {self.pretraining_left()} "
                               f"of {total} updates before the first weights")
        try:
            with self.prefetcher(self.replay_batches().demos, "pretrain") as batches:
                while self.pretraining_left() and not self.stopping():
                    demos = self.next_batches(batches)
                    if demos is None:
                        continue
                    metrics = self.agent.pretrain(demos)
                    self.counters["pretrain_updates"] += 1
                    self.counters["updates"] = self.agent.step
                    now = time.monotonic()
                    if now - last_log >= self.log_every_s:
                        per_s = rate.update(self.agent.step, now)
                        eta = format_duration(self.pretraining_left() / per_s) if per_s > 0 \
                            else "?"
                        self.get_logger().info(
                            f"pretrain {self.agent.step}/{total} | {per_s:.2f} upd/s | expert "
                            f"{metrics.get('loss/expert', float('nan')):.3g} | ETA {eta}")
                        log.write(self.agent.step, {**metrics, "updates_per_s": per_s})
                        last_log = now
        except NoDemos as why:
            self.get_logger().warning(f"pretraining skipped: {why}")
        finally:
            log.close()
        if not self.stopping():
            self.get_logger().info(f"pretraining done at update {self.agent.step}; publishing "
                                   f"the first weights")
            self.publish_weights()

    def train_loop(self) -> None:
        try:
            if self.pretraining_left():
                self.pretrain()
            self.train_online()
        except Exception as err:  # noqa: BLE001 - a dead training thread must be loud
            if rclpy.ok(context=self.context):
                self.fail(f"training stopped: {type(err).__name__}: {err}")
                raise
            # Ctrl-C: rclpy's signal handler shuts the context down before the node is told to
            # stop, and the next publish or service call of this thread raises. A shutdown,
            # not a failure: fall through to the final checkpoint.
            self.get_logger().info(f"training ended by the shutdown at update "
                                   f"{self.agent.step} ({type(err).__name__})")
        finally:
            if self.failed is None:
                self.save_checkpoint()
                if rclpy.ok(context=self.context):
                    self.publish_weights()
        if not self.finished.done():
            self.finished.set_result(True)

    def train_online(self) -> None:
        rate, last_log, last_ckpt = RateMeter(), time.monotonic(), time.monotonic()
        waited = self.counters["batch_wait_s"]
        with self.prefetcher(self.replay_batches().update, "online") as prefetch:
            while not self.stopping():
                if self.max_updates and self.agent.step >= self.max_updates:
                    break
                batches = self.next_batches(prefetch)
                if batches is None:
                    continue
                start = time.monotonic()
                metrics = self.agent.train(batches.main, batches.positive)
                self.counters["train_s"] += time.monotonic() - start
                self.counters["updates"] = self.agent.step
                self.counters["demo_sequences"] += batches.demo_sequences
                if metrics.get("skipped", 0.0):
                    self.counters["skipped_updates"] += 1
                if self.agent.step % self.publish_every == 0:
                    self.publish_weights()
                now = time.monotonic()
                if now - last_ckpt >= self.checkpoint_every_s:
                    self.save_checkpoint()
                    last_ckpt = now
                if now - last_log >= self.log_every_s:
                    wait = (self.counters["batch_wait_s"] - waited) / (now - last_log)
                    self.log_progress(metrics, rate.update(self.agent.step, now), wait)
                    last_log, waited = now, self.counters["batch_wait_s"]

    def next_batches(self, prefetch: Prefetcher):
        """prefetch.get(), counting the time the training thread waited for it."""
        before = prefetch.waited_s
        try:
            return prefetch.get()
        finally:
            self.counters["batch_wait_s"] += prefetch.waited_s - before

    def sample(self, table: str, batch_size: int, wait: float, cancel: threading.Event):
        """(a batch of `table`'s sequences of the agent's length, "") or (None, why not);
        a miss of "main" or "expert" pauses 0.2 s (or until `cancel`)."""
        request = Sample.Request(table=table, batch_size=batch_size,
                                 sequence_length=self.agent.sequence_length, timeout_s=wait)
        answer = self.call(self.cli_sample, request, wait + 30.0, cancel)
        if answer is None or not answer.ready:
            if table == "main" and not cancel.is_set():
                self.counters["not_ready"] += 1
            if table != "positive":
                cancel.wait(0.2)
            return None, answer.message if answer is not None else "no answer"
        return tensor_conversions.tensors_to_arrays(answer.batch.tensors), ""

    def call(self, client, request, timeout: float, cancel: threading.Event):
        """A service call from the training or prefetch thread; None once `cancel` is set, the
        node stops or `timeout` passes, and then no request is left pending."""
        if cancel.is_set() or self.stopping():
            return None
        if not client.service_is_ready():
            cancel.wait(0.5)
            return None
        done = threading.Event()
        future = client.call_async(request)
        future.add_done_callback(lambda _: done.set())
        end = time.monotonic() + timeout
        while not done.wait(0.1):
            if cancel.is_set() or self.stopping() or time.monotonic() > end:
                client.remove_pending_request(future)
                return None
        return future.result()

    def publish_weights(self) -> None:
        payload, digest = weights_codec.encode(self.agent.acting_weights())
        self.version += 1
        msg = PolicyWeights(version=self.version, learner_step=self.agent.step,
                            config_hash=self.agent.config_hash, checksum=digest,
                            format=weights_codec.FORMAT, payload=payload)
        msg.header.stamp = self.get_clock().now().to_msg()
        self.pub_weights.publish(msg)

    def save_checkpoint(self) -> None:
        path = self.checkpoints.next_path(self.agent.step)
        self.agent.save_checkpoint(path)
        self.checkpoints.commit(path)
        self.get_logger().info(f"checkpoint {path.name} at update {self.agent.step}")

    def log_progress(self, metrics: dict[str, float], rate: float, wait: float) -> None:
        """A progress line and a metrics row; `wait`: the share of the time since the last one
        that training waited for batches."""
        future = self.cli_stats.call_async(Stats.Request()) if self.cli_stats.service_is_ready() \
            else None
        if future is not None:
            future.add_done_callback(lambda f: self.replay_stats.update(
                zip(f.result().keys, f.result().values)) if f.result() else None)
        eta = ""
        if self.max_updates and rate > 0:
            eta = f" | ETA {format_duration((self.max_updates - self.agent.step) / rate)}"
        losses = " ".join(f"{k.split('/')[-1]} {v:.3g}" for k, v in list(metrics.items())[:4])
        steps = int(self.replay_stats.get("steps", 0))
        self.get_logger().info(f"update {self.agent.step} | {rate:.2f} upd/s | waiting for data "
                               f"{100 * wait:.0f}% | replay {steps} steps | {losses}{eta}")
        self.metrics.write(self.agent.step, {**metrics, "updates_per_s": rate,
                                             "batch_wait_fraction": wait,
                                             "replay_steps": float(steps)})

    def stop(self) -> None:
        """Finish the current update, then checkpoint (done by the training thread)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
            self.metrics.close()

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        stats = dict(self.counters, weights_version=self.version)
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
