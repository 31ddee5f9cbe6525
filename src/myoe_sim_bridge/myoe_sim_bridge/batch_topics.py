"""The sim bridge's batch interface (num_envs > 1): an EnvBatch served over
  pub  observation_batch (myoe_msgs/ObservationBatch)   sub  action_batch (myoe_msgs/ActionBatch)
`reset` starts an episode in every env (answering with env 0's first observation) and
publishes the batch; an action batch that answers every env's current (episode_id, step) steps
them all, where an env whose episode has just ended starts its next one on its own instead;
one wrong-size or non-finite action rejects the whole batch.

With `groups` G > 1 the envs form G groups of N / G (group g: envs g N / G ..), each its own
batch (first_env says which): reset publishes G batches, and an action batch for one group
steps that group alone and publishes its next observations at once, so while the actor computes
one group's actions the simulator steps another (two groups keep both of 2 cores busy where one
batch leaves each side waiting for the other)."""

from __future__ import annotations

from myoe_msgs.msg import ActionBatch, Observation, ObservationBatch
from myoe_msgs.srv import Reset

from myoe_robot_interface import conversions, qos
from myoe_sim_bridge.env_batch import EnvBatch


class BatchTopics:
    """The batch topics of `bridge` (a SimBridgeNode), which keeps the counts and the logs."""

    def __init__(self, bridge, batch: EnvBatch, groups: int = 1) -> None:
        self.bridge, self.batch = bridge, batch
        self.size = len(batch) // groups  # envs per group (bridge_params: groups divides N)
        self.pub = bridge.create_publisher(ObservationBatch, "observation_batch", qos.STEPS)
        self.sub = bridge.create_subscription(ActionBatch, "action_batch", self.on_actions,
                                              qos.STEPS)

    def reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        batch, bridge = self.batch, self.bridge
        if batch.running:
            obs, finished = batch.interrupt()
            self.publish_groups(obs)
            for done in finished:
                bridge.log_episode(done.episode_id, done.steps, done.episode_return,
                                   done.success)
        try:
            obs = batch.reset(None if request.seed < 0 else int(request.seed))
        except Exception as err:  # a simulator failure is the caller's to see, not a crash
            response.success, response.message = False, f"reset failed: {err}"
            bridge.get_logger().error(response.message)
            return response
        response.observation = self.publish_groups(obs)
        response.success = True
        response.message = f"episodes {batch.episode_ids[0]}-{batch.episode_ids[-1]}"
        return response

    def on_actions(self, msg: ActionBatch) -> None:
        batch, bridge, first = self.batch, self.bridge, int(msg.first_env)
        try:
            if len(msg.actions) != self.size or first % self.size or first >= len(batch):
                raise conversions.ConversionError(
                    f"{len(msg.actions)} actions from env {first}: this bridge takes "
                    f"{self.size} per batch, from env {', '.join(map(str, self.firsts))}")
            values = [conversions.action_to_array(a, bridge.spec.action_dim)
                      for a in msg.actions]
        except conversions.ConversionError as err:
            bridge.counts["rejected_actions"] += 1
            bridge.get_logger().error(f"action batch rejected: {err}")
            return
        keys = batch.keys[first:first + self.size]
        if not batch.running or [(a.episode_id, a.step) for a in msg.actions] != keys:
            bridge.counts["stale_actions"] += 1
            return
        obs, finished = batch.step([bridge.spec.clip_action(v) for v in values], first)
        bridge.count_steps(sum(1 for o in obs if not o["is_first"]))
        self.publish(obs, first)
        for done in finished:
            bridge.counts["episodes"] += 1
            bridge.log_episode(done.episode_id, done.steps, done.episode_return, done.success)

    @property
    def firsts(self) -> range:
        """The first env of every group."""
        return range(0, len(self.batch), self.size)

    def publish_groups(self, observations: list[dict]) -> Observation:
        """Publish all N observations, a batch per group; returns env 0's Observation."""
        out = [self.publish(observations[first:first + self.size], first)
               for first in self.firsts]
        return out[0]

    def publish(self, observations: list[dict], first: int = 0) -> Observation:
        """Publish the observations of envs first.. as one ObservationBatch (env 0's joints
        and images on their own topics); returns the batch's first Observation."""
        bridge = self.bridge
        stamp = conversions.stamp_now(bridge.get_clock())
        msg = ObservationBatch()
        msg.header.stamp, msg.header.frame_id = stamp, bridge.frame_id
        msg.first_env = first
        keys = self.batch.keys[first:first + len(observations)]
        msg.observations = [conversions.make_observation(
            obs, episode_id=episode_id, step=step, stamp=stamp, frame_id=bridge.frame_id)
            for obs, (episode_id, step) in zip(observations, keys)]
        self.pub.publish(msg)
        if first == 0:
            bridge.publish_env0(msg.observations[0])
        return msg.observations[0]
