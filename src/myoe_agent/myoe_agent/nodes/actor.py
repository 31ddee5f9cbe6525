"""Actor node: runs the current policy on every observation of one robot and publishes the action;
collects episodes for the replay server; picks up new weights from the learner between steps.

Interfaces (relative names follow the node's namespace, so one namespace holds one robot):
  sub  observation (myoe_msgs/Observation)        pub  action (myoe_msgs/Action)
  sub  policy_weights (transient local)           pub  episode_result (myoe_msgs/EpisodeResult)
  cli  get_spec, reset (the robot)                cli  replay/insert (myoe_msgs/InsertChunk)
  srv  actor/set_mode (myoe_msgs/SetMode)         cli  replay/may_insert (myoe_msgs/MayInsert)
  srv  actor/stats (myoe_msgs/Stats)

In a lockstep simulation the actor waits before each training reset while the learner lags the
replay's train ratio (nodes/ratio_hold.py; parameter hold_for_learner), so updates per env step
do not depend on machine load; a robot with a control rate is never held.

Every reset answer is read: a refused or failed reset (a real arm that cannot reach its reset
pose, a servo error) is logged with the robot's message and tried again `reset_retries` times,
`reset_retry_delay_s` apart; then the actor ends the run with exit status 1 and that message, and
bringup stops the graph and reports it.
"""

from __future__ import annotations

import sys
import threading
import time

import numpy as np
from myoe_msgs.msg import Action, EpisodeResult, Observation, PolicyWeights
from myoe_msgs.srv import InsertChunk, Reset, SetMode, Stats
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.task import Future

from myoe_agent import tensor_conversions
from myoe_agent.core import weights_codec
from myoe_agent.core.episode import EpisodeError
from myoe_agent.core.episode_buffer import EpisodeBuffer
from myoe_agent.nodes import agent_setup
from myoe_agent.nodes.ratio_hold import RatioHold, check_setting, holds_for_learner
from myoe_robot_interface import conversions, params, qos
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.spec import RobotSpec

MODES = ("train", "eval")
STOP_WAIT_S = 10.0  # after max_episodes: how long the last inserts may take to be answered


class ActorNode(Node):
    """One actor for one robot; see the module docstring for its interfaces."""

    def __init__(self, **kwargs) -> None:
        super().__init__("actor", **kwargs)
        self.mode = params.declare(self, "mode", "train", "train (sampled actions, episodes "
                                   "stored) or eval (deterministic, counted apart)")
        self.eval_interval = params.declare(self, "eval_interval", 0, "train episodes between "
                                            "evaluation rounds (0: never switch by itself)")
        self.eval_episodes = params.declare(self, "eval_episodes", 5, "episodes per round")
        self.chunk_length = params.declare(self, "chunk_length", 0, "send long episodes in "
                                           "chunks of this many steps (0: whole episodes)")
        self.store_eval = params.declare(self, "store_eval_episodes", False, "also send eval "
                                         "episodes to the replay server (it counts and drops)")
        self.max_episodes = params.declare(self, "max_episodes", 0, "stop after this many "
                                           "episodes (0: run until shut down)")
        self.reset_seed = params.declare(self, "seed", 0, "seed of the first reset of the robot")
        replay_srv = params.declare(self, "replay_service", "/replay/insert", "InsertChunk srv")
        self.may_insert_srv = params.declare(self, "may_insert_service", "/replay/may_insert",
                                             "MayInsert srv of the replay's train ratio")
        self.hold_setting = check_setting(params.declare(
            self, "hold_for_learner", "auto", "wait before a training reset while the learner "
            "lags the replay's train ratio: auto (a lockstep simulation waits, a robot with a "
            "control rate never does), true or false"))
        weights_topic = params.declare(self, "weights_topic", "/policy_weights", "weights topic")
        self.wait_for_weights = params.declare(
            self, "wait_for_weights", True, "start the first episode only with the learner's "
            "weights (a pretrained policy, never this actor's random initialisation)")
        self.reset_retries = params.declare(
            self, "reset_retries", 2, "a reset the robot refuses or fails is tried again this "
            "many times; then the actor ends the run (exit status 1, the robot's message)")
        self.reset_retry_delay_s = params.declare(self, "reset_retry_delay_s", 2.0, "wait "
                                                  "between a failed reset and the next try")
        if self.mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {self.mode!r}")
        if self.reset_retries < 0 or self.reset_retry_delay_s < 0:
            raise ValueError("reset_retries and reset_retry_delay_s must not be negative")

        self.agent_params = agent_setup.declare_agent_params(self)
        self.replay_service, self.weights_topic = replay_srv, weights_topic
        self.finished = Future()  # done after max_episodes, or after a reset that failed
        self.failure = ""  # why the run ended early ('' : it did not)
        self._reset_failures = 0
        self._retry_timer = None
        self.ready = False
        self.policy_version = 0
        self._pending: tuple[int, dict] | None = None
        self._lock = threading.Lock()
        self._inserts_in_flight = 0
        self._weights_ready = threading.Condition()
        self._weights_msg: PolicyWeights | None = None
        self._closing = False
        self._decoder = threading.Thread(target=self.decode_weights_loop, name="weights",
                                         daemon=True)
        self.counts = {"train_episodes": 0, "eval_episodes": 0, "env_steps": 0,
                       "weights_applied": 0, "weights_refused": 0, "bad_observations": 0,
                       "chunks_sent": 0, "chunks_refused": 0, "chunks_failed": 0}
        self._eval_left = 0
        self._told_waiting = -60.0
        self._name = self.get_fully_qualified_name()
        self._io = MutuallyExclusiveCallbackGroup()
        self.spec_waiter = params.SpecWaiter(self, "get_spec", self.setup, callback_group=self._io)

    def setup(self, spec: RobotSpec) -> None:
        """Build the agent for the robot's spec, then open the interfaces and start."""
        self.spec = spec
        self.agent = agent_setup.make_agent(self.agent_params, spec)
        self.buffer = EpisodeBuffer(spec, self.chunk_length)
        self.state = None
        self.pub_action = self.create_publisher(Action, "action", qos.STEPS)
        self.pub_result = self.create_publisher(EpisodeResult, "episode_result", qos.STEPS)
        self.sub_obs = self.create_subscription(Observation, "observation", self.on_observation,
                                                qos.STEPS)
        self.sub_weights = self.create_subscription(PolicyWeights, self.weights_topic,
                                                    self.on_weights, qos.LATCHED,
                                                    callback_group=self._io)
        self.cli_reset = self.create_client(Reset, "reset", callback_group=self._io)
        self.cli_insert = self.create_client(InsertChunk, self.replay_service,
                                             callback_group=self._io)
        self.hold = RatioHold(self, self.may_insert_srv, lambda: self._inserts_in_flight,
                              callback_group=self._io) \
            if holds_for_learner(self.hold_setting, spec) else None
        self.srv_mode = self.create_service(SetMode, "actor/set_mode", self.on_set_mode)
        self.srv_stats = self.create_service(Stats, "actor/stats", self.on_stats)
        self.tmr_start = self.create_timer(0.1, self.start_first_episode,
                                           callback_group=self._io)
        self._decoder.start()
        self.ready = True
        self.get_logger().info(f"actor for {spec.robot}/{spec.task} in {self.mode} mode, "
                               f"agent {self.agent_params['agent']}/"
                               f"{self.agent_params['preset']}; "
                               f"{'held' if self.hold else 'never held'} by the train ratio")

    # --- episodes ----------------------------------------------------------------------------

    def start_first_episode(self) -> None:
        """Start once the robot can reset and (in train mode) the replay server can store."""
        if not self.cli_reset.service_is_ready():
            return
        if self.mode == "train" and not self.cli_insert.service_is_ready():
            return
        if self.wait_for_weights and not self.policy_version:
            self.apply_pending_weights()
            if not self.policy_version:
                now = time.monotonic()
                if now - self._told_waiting >= 30.0:
                    self._told_waiting = now
                    self.get_logger().info(f"waiting for the first weights on "
                                           f"{self.weights_topic} (the learner may be "
                                           f"pretraining)")
                return
        self.tmr_start.cancel()
        self.request_reset(int(self.reset_seed))

    def request_reset(self, seed: int = -1) -> None:
        if self.max_episodes and self.episodes_done >= self.max_episodes:
            self.get_logger().info(f"{self.episodes_done} episodes done; stopping once the "
                                   f"replay server has answered the last inserts")
            self._stop_deadline = time.monotonic() + STOP_WAIT_S
            self.tmr_stop = self.create_timer(0.05, self.finish_when_delivered,
                                              callback_group=self._io)
            return
        if self.hold is not None and self.current_mode == "train":
            self.hold.wait_then(lambda: self.call_reset(seed))
            return
        self.call_reset(seed)

    def call_reset(self, seed: int) -> None:
        self.cli_reset.call_async(Reset.Request(seed=seed)).add_done_callback(
            lambda future: self.on_reset_answer(future, seed))

    def on_reset_answer(self, future, seed: int) -> None:
        """A refused or failed reset is tried again, `reset_retries` times; then the run ends."""
        answer = future.result()
        if answer is not None and answer.success:
            self._reset_failures = 0
            return
        message = answer.message if answer is not None else "the robot did not answer"
        self._reset_failures += 1
        tries = self.reset_retries + 1
        if self._reset_failures < tries:
            self.get_logger().warn(f"reset failed ({self._reset_failures}/{tries}): {message}; "
                                   f"trying again in {self.reset_retry_delay_s:g} s")

            def retry() -> None:
                self._retry_timer.cancel()
                self.call_reset(seed)

            self._retry_timer = self.create_timer(max(self.reset_retry_delay_s, 1e-3), retry,
                                                  callback_group=self._io)
            return
        self.failure = f"the robot's reset failed {tries} times: {message}"
        self.get_logger().error(f"{self.failure}; ending the run")
        if not self.finished.done():
            self.finished.set_result(False)

    @property
    def episodes_done(self) -> int:
        return self.counts["train_episodes"] + self.counts["eval_episodes"]

    def on_observation(self, msg: Observation) -> None:
        try:
            row = conversions.observation_to_arrays(msg)
            self.buffer.add_observation(row)
        except (conversions.ConversionError, EpisodeError) as err:
            self.counts["bad_observations"] += 1
            self.get_logger().error(f"observation {msg.episode_id}/{msg.step} refused: {err}")
            return
        if msg.is_first:
            self.episode_id, self.state = msg.episode_id, None
        if not msg.is_first:
            self.counts["env_steps"] += 1
        if msg.is_last:
            self.finish_episode()
            return
        self.apply_pending_weights()
        batch = {k: v[None] for k, v in row.items() if k in self.spec.observation_shapes()}
        batch["is_first"] = np.array([msg.is_first])
        action, self.state = self.agent.act(batch, self.state, self.current_mode)
        action = action[0]
        self.buffer.add_action(action)
        self.pub_action.publish(conversions.make_action(
            action, episode_id=msg.episode_id, step=msg.step,
            stamp=self.get_clock().now().to_msg(), policy_version=self.policy_version))
        self.send_ready_chunks()

    @property
    def current_mode(self) -> str:
        return "eval" if self._eval_left > 0 or self.mode == "eval" else "train"

    def finish_episode(self) -> None:
        mode = self.current_mode
        self.counts[f"{mode}_episodes"] += 1
        self.send_ready_chunks(mode)
        self.pub_result.publish(EpisodeResult(
            actor=self._name, episode_id=self.episode_id, mode=mode,
            train_episodes=self.counts["train_episodes"],
            eval_episodes=self.counts["eval_episodes"], env_steps=self.counts["env_steps"],
            episode_return=self.buffer.episode_return, success=self.buffer.succeeded,
            length=self.buffer.length - 1, policy_version=self.policy_version))
        if mode == "eval" and self._eval_left > 0:
            self._eval_left -= 1
        elif (mode == "train" and self.eval_interval
              and self.counts["train_episodes"] % self.eval_interval == 0):
            self._eval_left = self.eval_episodes
        self.request_reset()

    def send_ready_chunks(self, mode: str | None = None) -> None:
        mode = mode or self.current_mode
        while self.buffer.chunk_ready():
            columns, index, final = self.buffer.take_chunk()
            if mode == "eval" and not self.store_eval:
                continue
            chunk = tensor_conversions.episode_to_chunk(
                columns, source=self._name, episode_id=self.episode_id, chunk_index=index,
                is_final=final, mode=mode, stamp=self.get_clock().now().to_msg())
            self._inserts_in_flight += 1
            self.cli_insert.call_async(InsertChunk.Request(chunk=chunk)).add_done_callback(
                self.on_insert_answer)
            self.counts["chunks_sent"] += 1

    def finish_when_delivered(self) -> None:
        """End (max_episodes reached) when every insert is answered and the last results are
        acknowledged, or STOP_WAIT_S after the last episode: exiting at once lost them."""
        if self.finished.done():
            return
        if self._inserts_in_flight > 0 and time.monotonic() < self._stop_deadline:
            return
        if self._inserts_in_flight > 0:
            self.get_logger().error(f"{self._inserts_in_flight} inserts unanswered after "
                                    f"{STOP_WAIT_S:g} s; stopping anyway")
        self.pub_result.wait_for_all_acked(Duration(seconds=2.0))
        self.tmr_stop.cancel()
        self.finished.set_result(True)

    def on_insert_answer(self, future) -> None:
        self._inserts_in_flight -= 1
        answer = future.result()
        if answer is None:
            self.counts["chunks_failed"] += 1
            self.get_logger().error("replay server did not answer an insert")
        elif not answer.accepted:
            self.counts["chunks_refused"] += 1
            self.get_logger().error(f"replay server refused a chunk: {answer.message}")

    # --- weights -----------------------------------------------------------------------------

    def on_weights(self, msg: PolicyWeights) -> None:
        """Hand the message to the decoding thread (the newest wins); control never waits."""
        with self._weights_ready:
            self._weights_msg = msg
            self._weights_ready.notify()

    def decode_weights_loop(self) -> None:
        """Decode and check weights off the executor; the swap happens between two steps."""
        while True:
            with self._weights_ready:
                while self._weights_msg is None and not self._closing:
                    self._weights_ready.wait()
                if self._closing:
                    return
                msg, self._weights_msg = self._weights_msg, None
            self.decode_weights(msg)

    def decode_weights(self, msg: PolicyWeights) -> None:
        try:
            if msg.config_hash != self.agent.config_hash:
                raise weights_codec.WeightsError(
                    f"config hash {msg.config_hash[:12]} is not this actor's "
                    f"{self.agent.config_hash[:12]} (learner and actor run different configs)")
            tensors = weights_codec.decode(bytes(msg.payload), msg.checksum, msg.format)
        except weights_codec.WeightsError as err:
            self.counts["weights_refused"] += 1
            self.get_logger().error(f"weights v{msg.version} refused: {err}; keeping "
                                    f"v{self.policy_version}")
            return
        with self._lock:
            self._pending = (msg.version, tensors)

    def apply_pending_weights(self) -> None:
        with self._lock:
            pending, self._pending = self._pending, None
        if pending is None:
            return
        version, tensors = pending
        try:
            self.agent.load_acting_weights(tensors)
        except ValueError as err:
            self.counts["weights_refused"] += 1
            self.get_logger().error(f"weights v{version} refused: {err}; keeping "
                                    f"v{self.policy_version}")
            return
        self.policy_version = version
        self.counts["weights_applied"] += 1

    # --- services ----------------------------------------------------------------------------

    def on_set_mode(self, request: SetMode.Request, response: SetMode.Response):
        if request.mode not in MODES:
            response.success, response.message = False, f"mode must be one of {MODES}"
            return response
        self.mode, self._eval_left = request.mode, 0
        response.success, response.message = True, f"mode is {request.mode}"
        return response

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        stats = dict(self.counts, policy_version=self.policy_version)
        if self.ready:
            stats.update(self.hold.stats() if self.hold else {"held_s": 0.0, "holds": 0,
                                                               "held_now": 0.0})
        response.keys, response.values = list(stats), [float(v) for v in stats.values()]
        return response

    def destroy_node(self) -> None:
        with self._weights_ready:
            self._closing = True
            self._weights_ready.notify()
        if self._decoder.is_alive():
            self._decoder.join(timeout=5.0)
        super().destroy_node()


def main(args=None) -> int:
    # single-threaded on purpose: rclpy's MultiThreadedExecutor re-submits a pending task
    # (every service answer is one) until a worker picks it up, and on 2 busy cores that
    # spin took the actor from ~200 to ~10 steps/s; weights decode in a thread of their own
    return run_node(ActorNode, name="actor", executor=SingleThreadedExecutor,
                    until=lambda node: node.finished, failure=lambda node: node.failure,
                    args=args)


if __name__ == "__main__":
    sys.exit(main())
