"""Actor node: runs the current policy on every observation of one robot and publishes the action;
collects episodes for the replay server; picks up new weights from the learner between steps.
What it decides (episodes, the eval schedule, weight swaps, reset retries, the stop) is
core.loops.actor_loop's; this node declares the parameters, converts messages and keeps the timers.

Interfaces (relative names follow the node's namespace, so one namespace holds one robot):
  sub  observation (myoe_msgs/Observation)        pub  action (myoe_msgs/Action)
  sub  policy_weights (transient local)           pub  episode_result (myoe_msgs/EpisodeResult)
  cli  get_spec, reset (the robot)                cli  replay/insert (myoe_msgs/InsertChunk)
  srv  actor/set_mode (myoe_msgs/SetMode)         cli  replay/may_insert (myoe_msgs/MayInsert)
  srv  actor/stats (myoe_msgs/Stats)
A robot whose get_spec says num_envs N > 1 (a batched sim bridge) is answered in batches, one
forward pass each (observation_batch in, action_batch out), and starts an env's next episode
itself; the actor resets it only at the start. Both go through one flow (on_rows, over
core.loops.actor_loop's observe_batch); nodes/actor_io.py holds the two sets of topics.

A lockstep simulation's actor waits before each training reset while the learner lags the
replay's train ratio (nodes/ratio_hold.py; parameter hold_for_learner); a robot with a control
rate is never held. A reset the robot refuses or fails `reset_retries` + 1 times ends the run
with exit status 1 and the robot's message, and bringup stops the graph and reports it.
"""

from __future__ import annotations

import dataclasses
import sys

from myoe_msgs.msg import EpisodeResult, PolicyWeights
from myoe_msgs.srv import InsertChunk, Reset, SetMode, Stats
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.task import Future

from myoe_agent import tensor_conversions
from myoe_agent.core.loops.actor_loop import ActorLoop, ActorSettings
from myoe_agent.core.loops.episode_report import EpisodeReport
from myoe_agent.core.runtime.agent_choice import AgentChoice, make_agent
from myoe_agent.nodes.actor_io import BatchIO, SingleIO
from myoe_agent.nodes.ratio_hold import RatioHold, check_setting, holds_for_learner
from myoe_robot_interface import params, qos
from myoe_robot_interface.executors import executor_factory
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.spec import RobotSpec


class ActorNode(Node):
    """One actor for one robot; see the module docstring. The decisions are
    core.loops.actor_loop's."""

    def __init__(self, **kwargs) -> None:
        super().__init__("actor", **kwargs)
        self.settings = declare_settings(self, ActorSettings)
        check_setting(self.settings.hold_for_learner)
        self.agent_choice = declare_settings(self, AgentChoice)
        self.finished = Future()  # done after max_episodes, or after a reset that failed
        self.loop: ActorLoop | None = None
        self.ready = False
        self._name = self.get_fully_qualified_name()
        self._io = MutuallyExclusiveCallbackGroup()
        self.spec_waiter = params.SpecWaiter(self, "get_spec", self.setup, callback_group=self._io)

    def setup(self, spec: RobotSpec) -> None:
        """Build the agent for the robot's spec, then open the interfaces and start."""
        self.spec, io = spec, self._io
        self.agent = make_agent(self.agent_choice, spec)
        n = self.spec_waiter.num_envs
        self.loop = ActorLoop(self.agent, spec, self.settings, self.get_logger(), num_envs=n)
        self.report = EpisodeReport(self.loop.clock)
        self.pub_result = self.create_publisher(EpisodeResult, "episode_result", qos.STEPS)
        # a robot of N > 1 envs (a batched sim bridge) starts an env's next episode itself;
        # one of one env (a driver) waits for the actor's reset (get_spec's num_envs says which)
        self.restarts_itself = n > 1
        self.io = (BatchIO if n > 1 else SingleIO)(
            self, self.on_rows, self.loop.bad_observation, lambda: self.loop.policy_version)
        self.sub_weights = self.create_subscription(
            PolicyWeights, self.settings.weights_topic, self.loop.weights.offer, qos.LATCHED,
            callback_group=io)
        self.cli_reset = self.create_client(Reset, "reset", callback_group=io)
        self.cli_insert = self.create_client(InsertChunk, self.settings.replay_service,
                                             callback_group=io)
        self.hold = RatioHold(self, self.settings.may_insert_service,
                              lambda: self.loop.inserts_in_flight, callback_group=io) \
            if holds_for_learner(self.settings.hold_for_learner, spec) else None
        self.srv_mode = self.create_service(SetMode, "actor/set_mode", self.on_set_mode)
        self.srv_stats = self.create_service(Stats, "actor/stats", self.on_stats)
        self.tmr_start = self.create_timer(0.1, self.start_first_episode, callback_group=io)
        self.ready = True
        self.get_logger().info(f"actor for {spec.robot}/{spec.task} in {self.settings.mode} "
                               f"mode, agent {self.agent_choice.agent}/"
                               f"{self.agent_choice.preset}, {n} env(s); "
                               f"{'held' if self.hold else 'never held'} by the train ratio")

    # what tests and tools read: the loop's counts, version and failure
    counts = property(lambda self: self.loop.counts)
    policy_version = property(lambda self: self.loop.policy_version)
    failure = property(lambda self: self.loop.failure if self.loop else "")

    def start_first_episode(self) -> None:
        """Start once the robot can reset and (in train mode) the replay server can store."""
        can_store = self.loop.mode != "train" or self.cli_insert.service_is_ready()
        if self.cli_reset.service_is_ready() and can_store and self.loop.ready_to_start():
            self.tmr_start.cancel()
            self.request_reset(int(self.settings.seed))

    def request_reset(self, seed: int = -1) -> None:
        if not self.loop.next_episode():
            self.stop_when_delivered()
        elif self.hold is not None and self.loop.current_mode == "train":
            self.hold.wait_then(lambda: self.call_reset(seed))
        else:
            self.call_reset(seed)

    def call_reset(self, seed: int) -> None:
        self.cli_reset.call_async(Reset.Request(seed=seed)).add_done_callback(
            lambda future: self.on_reset_answer(future, seed))

    def on_reset_answer(self, future, seed: int) -> None:
        answer, io = future.result(), self._io
        verdict = self.loop.reset_answered(answer is not None and answer.success, answer.message
                                           if answer is not None else "the robot did not answer")
        if verdict == "retry":  # once, after the delay
            self._retry_timer = self.create_timer(
                max(self.settings.reset_retry_delay_s, 1e-3),
                lambda: (self._retry_timer.cancel(), self.call_reset(seed)), callback_group=io)
        elif verdict == "fail" and not self.finished.done():
            self.finished.set_result(False)

    def on_rows(self, rows: list, ids: list[int], steps: list[int], first: int) -> None:
        """One flow for one env or N: the rows through the loop, the chunks and results out,
        then the answer. A robot that waits for the reset (one env) gets no action for its
        episode's last observation but the reset; one that restarts its envs itself gets the
        answer (the row of an env whose episode ended is not applied), held while the learner
        lags when an env then starts a training episode. Once max_episodes are done nothing is
        answered (the episodes still running in other envs are not sent)."""
        loop = self.loop
        if loop.stop_deadline is not None:  # max_episodes done: another group's batch, late
            return
        out = loop.observe_batch(rows, ids, steps, first)
        if out is None:
            return
        self.send(out.chunks, out.ended)

        def reply() -> None:
            self.io.reply(out.actions, ids, steps, first)

        if not self.restarts_itself:
            if out.ended:
                self.request_reset()
            elif not all(r["is_last"] for r in rows):  # (a last observation again: nothing)
                reply()
            return
        if out.ended and not loop.next_episode():
            self.stop_when_delivered()
        elif out.ended and self.hold is not None and loop.current_mode == "train":
            self.hold.wait_then(reply)  # an env starts a training episode with this answer
        else:
            reply()

    def send(self, chunks, ended) -> None:
        """Episode chunks to the replay, episode results to whoever listens."""
        for chunk in chunks:
            self.cli_insert.call_async(InsertChunk.Request(chunk=tensor_conversions.episode_to_chunk(
                chunk.columns, source=self._name, episode_id=chunk.episode_id,
                chunk_index=chunk.index, is_final=chunk.final, mode=chunk.mode,
                stamp=self.get_clock().now().to_msg()))).add_done_callback(self.on_insert_answer)
        for end in ended:
            self.pub_result.publish(EpisodeResult(actor=self._name, **dataclasses.asdict(end)))
            self.get_logger().info(self.report.episode(end))
        if ended and (line := self.report.rate(self.loop.counts["env_steps"],
                                               self.loop.episodes_done)):
            self.get_logger().info(line)

    def on_insert_answer(self, future) -> None:
        answer = future.result()
        self.loop.insert_answered(None if answer is None else answer.accepted,
                                  "" if answer is None else answer.message)

    def stop_when_delivered(self) -> None:
        self.tmr_stop = self.create_timer(0.05, self.finish_when_delivered,
                                          callback_group=self._io)

    def finish_when_delivered(self) -> None:
        """End (max_episodes reached) once the loop says the last inserts are answered."""
        if self.finished.done() or not self.loop.may_finish():
            return
        self.pub_result.wait_for_all_acked(Duration(seconds=2.0))
        self.tmr_stop.cancel()
        self.finished.set_result(True)

    def on_set_mode(self, request: SetMode.Request, response: SetMode.Response):
        response.success, response.message = self.loop.set_mode(request.mode)
        return response

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        stats = dict(self.loop.stats(), **(self.hold.stats() if self.hold else
                                           {"held_s": 0.0, "holds": 0, "held_now": 0.0}))
        response.keys, response.values = list(stats), [float(v) for v in stats.values()]
        return response

    def destroy_node(self) -> None:
        if self.loop is not None:
            self.loop.close()
        super().destroy_node()


def main(args=None) -> int:
    # single-threaded on purpose: rclpy's MultiThreadedExecutor re-submits a pending task
    # (every service answer is one) until a worker picks it up, and on 2 busy cores that
    # spin took the actor from ~200 to ~10 steps/s; weights decode in a thread of their own.
    # Which single-threaded one (SingleThreadedExecutor or the EventsExecutor): executors.py
    return run_node(ActorNode, name="actor", executor=executor_factory(),
                    until=lambda node: node.finished, failure=lambda node: node.failure,
                    args=args)


if __name__ == "__main__":
    sys.exit(main())
