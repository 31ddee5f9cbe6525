"""The sim bridge's topics over its EnvBatch, for one env or N.

With one env they are a hardware driver's (the robot interface):
  pub  observation (myoe_msgs/Observation)              sub  action (myoe_msgs/Action)
and the env waits for `reset` after its episode's last observation (EnvBatch auto_restart
off). With N > 1 they are the batch topics:
  pub  observation_batch (myoe_msgs/ObservationBatch)   sub  action_batch (myoe_msgs/ActionBatch)
and an env whose episode has just ended starts its next one on its own when the next action
batch comes. Either way `reset` starts an episode in every env (answering with env 0's first
observation); a reset in the middle first republishes each env's current observation with
is_last set (it replaces that step as the episode's last); an action (batch) that answers every
env's current (episode_id, step) steps them; one for another step, or for an env that waits for
its reset, is ignored and counted (stale); a wrong-size or non-finite action rejects the whole
batch (counted, rejected).

With `groups` G > 1 the envs form G groups of N / G (group g: envs g N / G ..), each its own
batch (first_env says which): reset publishes G batches, and an action batch for one group
steps that group alone and publishes its next observations at once, so while the actor computes
one group's actions the simulator steps another (two groups keep both of 2 cores busy where one
batch leaves each side waiting for the other)."""

from __future__ import annotations

import copy

from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from myoe_msgs.srv import Reset

from myoe_robot_interface import conversions, qos
from myoe_sim_bridge.env_batch import EnvBatch


class BatchTopics:
    """The topics of `bridge` (a SimBridgeNode, which keeps the counts and the logs) over
    `batch`: the single-env ones for a batch of one, else the batch ones."""

    def __init__(self, bridge, batch: EnvBatch, groups: int = 1) -> None:
        self.bridge, self.batch = bridge, batch
        self.single = len(batch) == 1
        self.size = len(batch) // groups  # envs per group (bridge_params: groups divides N)
        self.last: list[Observation | None] = [None] * len(batch)  # each env's, as published
        if self.single:
            self.pub = bridge.create_publisher(Observation, "observation", qos.STEPS)
            self.sub = bridge.create_subscription(
                Action, "action", lambda msg: self.on_actions([msg], 0), qos.STEPS)
        else:
            self.pub = bridge.create_publisher(ObservationBatch, "observation_batch", qos.STEPS)
            self.sub = bridge.create_subscription(
                ActionBatch, "action_batch",
                lambda msg: self.on_actions(list(msg.actions), int(msg.first_env)), qos.STEPS)

    def reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        batch, bridge = self.batch, self.bridge
        if batch.running:
            # an env that waits for this reset has published its last observation already
            repeat = not all(batch.waiting(i) for i in range(len(batch)))
            _, finished = batch.interrupt()
            for first in self.firsts if repeat else ():
                ends = [copy.copy(m) for m in self.last[first:first + self.size]]
                for msg in ends:  # the current observations again, now the last ones
                    msg.is_last = True
                self.send(ends, first)
            self.count_ended(finished)
        try:
            obs = batch.reset(None if request.seed < 0 else int(request.seed))
        except Exception as err:  # a simulator failure is the caller's to see, not a crash
            response.success, response.message = False, f"reset failed: {err}"
            bridge.get_logger().error(response.message)
            return response
        response.observation = [self.publish(obs[first:first + self.size], first)
                                for first in self.firsts][0]
        response.success = True
        ids = batch.episode_ids
        response.message = f"episode {ids[0]}" if self.single else \
            f"episodes {ids[0]}-{ids[-1]}"
        return response

    def on_actions(self, actions: list[Action], first: int) -> None:
        batch, bridge = self.batch, self.bridge
        try:
            if len(actions) != self.size or first % self.size or first >= len(batch):
                raise conversions.ConversionError(
                    f"{len(actions)} actions from env {first}: this bridge takes "
                    f"{self.size} per batch, from env {', '.join(map(str, self.firsts))}")
            values = [conversions.action_to_array(a, bridge.spec.action_dim) for a in actions]
        except conversions.ConversionError as err:
            bridge.counts["rejected_actions"] += 1
            where = f" for {actions[0].episode_id}/{actions[0].step}" if self.single else \
                " batch"
            bridge.get_logger().error(f"action{where} rejected: {err}")
            return
        envs = range(first, first + self.size)
        if not batch.running or [(a.episode_id, a.step) for a in actions] != \
                batch.keys[first:first + self.size] or any(batch.waiting(i) for i in envs):
            bridge.counts["stale_actions"] += 1
            return
        obs, finished = batch.step([bridge.spec.clip_action(v) for v in values], first)
        bridge.count_steps(sum(1 for o in obs if not o["is_first"]))
        self.publish(obs, first)
        self.count_ended(finished)

    def count_ended(self, finished) -> None:
        for done in finished:
            self.bridge.counts["episodes"] += 1
            self.bridge.log_episode(done.episode_id, done.steps, done.episode_return,
                                    done.success)

    @property
    def firsts(self) -> range:
        """The first env of every group."""
        return range(0, len(self.batch), self.size)

    def publish(self, observations: list[dict], first: int = 0) -> Observation:
        """Publish the observations of envs first.. (env 0's joints and images on their own
        topics too); returns the first one's Observation."""
        bridge = self.bridge
        stamp = conversions.stamp_now(bridge.get_clock())
        keys = self.batch.keys[first:first + len(observations)]
        msgs = [conversions.make_observation(obs, episode_id=episode_id, step=step,
                                             stamp=stamp, frame_id=bridge.frame_id)
                for obs, (episode_id, step) in zip(observations, keys)]
        self.send(msgs, first)
        if first == 0:
            bridge.publish_env0(msgs[0])
        return msgs[0]

    def send(self, msgs: list[Observation], first: int) -> None:
        """One env's Observation, or the group's ObservationBatch."""
        self.last[first:first + len(msgs)] = msgs
        if self.single:
            self.pub.publish(msgs[0])
            return
        batch = ObservationBatch(observations=msgs, first_env=first)
        batch.header.stamp, batch.header.frame_id = msgs[0].header.stamp, self.bridge.frame_id
        self.pub.publish(batch)
