"""The actor's side of a robot that steps N > 1 environments at once (a sim bridge with
num_envs N): one ObservationBatch in, one forward pass (core.actor_loop's observe_batch), one
ActionBatch out; from a bridge that steps its envs in groups, each group's batch is answered on
its own (first_env says which envs it holds).

  sub  observation_batch (myoe_msgs/ObservationBatch)   pub  action_batch (myoe_msgs/ActionBatch)

The robot starts an env's next episode by itself when one ends, so the actor resets it only
once, at the start. Where the node's reset would wait for the train ratio (a lockstep
simulation whose next episode trains), the batch's answer waits instead: the whole batch (or
group) holds while the learner catches up. Once max_episodes are done the actor stops
answering (another group's batch then is dropped too), and the episodes still running in the
other envs are not sent.
"""

from __future__ import annotations

from typing import Any

from myoe_msgs.msg import ActionBatch, ObservationBatch

from myoe_robot_interface import conversions, qos


class BatchIO:
    """The batch topics of one ActorNode (`node`: its loop, hold, send, stop_when_delivered)."""

    def __init__(self, node: Any) -> None:
        self.node = node
        self.pub = node.create_publisher(ActionBatch, "action_batch", qos.STEPS)
        self.sub = node.create_subscription(ObservationBatch, "observation_batch",
                                            self.on_batch, qos.STEPS)

    def on_batch(self, msg: ObservationBatch) -> None:
        node, loop = self.node, self.node.loop
        if loop.stop_deadline is not None:  # max_episodes done: another group's batch, late
            return
        try:
            rows, ids, steps = conversions.observation_batch_to_rows(msg)
        except conversions.ConversionError as err:
            first = msg.observations[0] if msg.observations else None
            loop.bad_observation(first.episode_id if first else 0, first.step if first else 0,
                                 err)
            return
        first = int(msg.first_env)
        out = loop.observe_batch(rows, ids, steps, first)
        if out is None:
            return
        node.send(out.chunks, out.ended)
        if out.ended and not loop.next_episode():
            node.stop_when_delivered()
            return

        def reply() -> None:
            self.pub.publish(conversions.make_action_batch(
                out.actions, episode_ids=ids, steps=steps,
                stamp=node.get_clock().now().to_msg(), policy_version=loop.policy_version,
                first_env=first))

        if out.ended and node.hold is not None and loop.current_mode == "train":
            node.hold.wait_then(reply)  # an env starts a training episode with this answer
        else:
            reply()
