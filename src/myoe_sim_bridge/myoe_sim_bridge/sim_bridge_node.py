"""sim_bridge: a simulator behind the robot interface, in lockstep.

Interfaces (relative names, so a namespace holds one robot):
  pub  observation (myoe_msgs/Observation)      sub  action (myoe_msgs/Action)
  pub  joint_states (sensor_msgs/JointState)    srv  reset (myoe_msgs/Reset)
  pub  camera/<name>/image_raw (rgb8)           srv  get_spec (myoe_msgs/GetSpec)
                                                srv  stats (myoe_msgs/Stats)

At start it builds the env (an unknown robot or task ends the process with an error naming
the valid ones) and waits for `reset`. Each action that answers the current observation
(episode_id, step) steps the simulator and publishes the next observation; an action for
another step or episode is ignored and counted (stale); a wrong-size or non-finite one is
logged, counted (rejected) and changes nothing. After is_last it waits for the next reset. A
reset in the middle of an episode first republishes the current observation with is_last set
(it replaces that step as the episode's last).

With `num_envs` N > 1 it steps N environments of the task in lockstep (env_batch.EnvBatch:
episode ids unique across the envs, env i seeded with seed * N + i) over the batch topics of
batch_topics.BatchTopics instead of observation/action; `get_spec` says num_envs; joint_states
and the camera topics show env 0. With `groups` G > 1 it steps the envs in G groups, each its
own batch, so the simulator steps one while the actor computes another's actions
(batch_topics). With N = 1 (the default) the topics and messages are a hardware driver's.
"""

from __future__ import annotations

import collections
import sys
import time

from myoe_msgs.msg import Action, Observation
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from myoe_robot_interface import conversions, qos
from myoe_robot_interface.executors import executor_factory
from myoe_robot_interface.run_node import run_node
from myoe_sim_bridge.batch_topics import BatchTopics
from myoe_sim_bridge.bridge_params import declare_bridge_params
from myoe_sim_bridge.env_batch import EnvBatch
from myoe_sim_bridge.envs.registry import make_env


class SimBridgeNode(Node):
    """One simulated robot; see the module docstring for its interfaces."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_bridge", **kwargs)
        p = declare_bridge_params(self)
        self.frame_id, self.num_envs = p.frame_id, p.num_envs
        n = p.num_envs
        self.batch = None if n == 1 else EnvBatch([make_env(p.robot, p.task, **dict(
            p.options, seed=EnvBatch.env_seed(p.options["seed"], i, n))) for i in range(n)])
        self.env = make_env(p.robot, p.task, **p.options) if n == 1 else self.batch.envs[0]
        self.spec = self.env.spec
        self.episode_id, self.step = 0, 0
        self.running = False
        self._last_msg: Observation | None = None
        self._return, self._succeeded = 0.0, False
        self.counts = {"steps": 0, "episodes": 0, "rejected_actions": 0, "stale_actions": 0}
        self._step_times: collections.deque[float] = collections.deque(maxlen=200)

        if self.batch is None:
            self.pub_obs = self.create_publisher(Observation, "observation", qos.STEPS)
            self.sub_action = self.create_subscription(Action, "action", self.on_action,
                                                       qos.STEPS)
        else:
            self.batch_topics = BatchTopics(self, self.batch, p.groups)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_images = {name: self.create_publisher(Image, f"camera/{name}/image_raw", 10)
                           for name in self.spec.camera_names}
        self.srv_reset = self.create_service(Reset, "reset", self.on_reset)
        self.srv_spec = self.create_service(GetSpec, "get_spec", self.on_get_spec)
        self.srv_stats = self.create_service(Stats, "stats", self.on_stats)
        self.get_logger().info(
            f"{p.robot}/{self.spec.task}: state {self.spec.state_dim}, cameras "
            f"{list(self.spec.camera_names)}, action {self.spec.action_dim}, "
            f"{self.spec.max_episode_steps} steps per episode"
            f"{f', {n} envs in lockstep' if n > 1 else ''}"
            f"{f' in {p.groups} groups' if p.groups > 1 else ''}; waiting for reset")

    # --- episodes ----------------------------------------------------------------------------

    def on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        if self.batch is not None:
            return self.batch_topics.reset(request, response)
        if self.running and self._last_msg is not None:
            self._last_msg.is_last = True  # the interrupted episode ends at its current step
            self.pub_obs.publish(self._last_msg)
            self._finish_episode()
        try:
            obs = self.env.reset(None if request.seed < 0 else int(request.seed))
        except Exception as err:  # a simulator failure is the caller's to see, not a crash
            response.success, response.message = False, f"reset failed: {err}"
            self.get_logger().error(response.message)
            return response
        self.episode_id += 1
        self.step, self.running = 0, True
        self._return, self._succeeded = 0.0, False
        response.observation = self._publish(obs)
        response.success, response.message = True, f"episode {self.episode_id}"
        return response

    def on_action(self, msg: Action) -> None:
        try:
            values = conversions.action_to_array(msg, self.spec.action_dim)
        except conversions.ConversionError as err:
            self.counts["rejected_actions"] += 1
            self.get_logger().error(f"action for {msg.episode_id}/{msg.step} rejected: {err}")
            return
        if not self.running or (msg.episode_id, msg.step) != (self.episode_id, self.step):
            self.counts["stale_actions"] += 1
            self.get_logger().debug(f"stale action for {msg.episode_id}/{msg.step} (now "
                                    f"{self.episode_id}/{self.step})")
            return
        obs = self.env.step(self.spec.clip_action(values))
        self.step += 1
        self.count_steps(1)
        self._return += float(obs["reward"])
        self._succeeded = self._succeeded or bool(obs["success"])
        self._publish(obs)
        if obs["is_last"]:
            self._finish_episode()

    def count_steps(self, steps: int) -> None:
        self.counts["steps"] += steps
        self._step_times.extend([time.monotonic()] * steps)

    def _finish_episode(self) -> None:
        self.running = False
        self.counts["episodes"] += 1
        self.log_episode(self.episode_id, self.step, self._return, self._succeeded)

    def log_episode(self, episode_id: int, steps: int, episode_return: float,
                     success: bool) -> None:
        self.get_logger().info(
            f"episode {episode_id}: {steps} steps, return {episode_return:.1f}, "
            f"{'success' if success else 'no success'} ({self.steps_per_second():.0f} steps/s)")

    def _publish(self, obs: dict) -> Observation:
        stamp = conversions.stamp_now(self.get_clock())
        msg = conversions.make_observation(obs, episode_id=self.episode_id, step=self.step,
                                           stamp=stamp, frame_id=self.frame_id)
        self.pub_obs.publish(msg)
        self.publish_env0(msg)
        self._last_msg = msg
        return msg

    def publish_env0(self, msg: Observation) -> None:
        """The observation's images and the (first) env's joints on their own topics."""
        for name, image in zip(msg.camera_names, msg.images):
            self.pub_images[name].publish(image)
        names, positions, velocities = self.env.joint_state()
        joints = JointState(name=list(names), position=positions.tolist(),
                            velocity=velocities.tolist())
        joints.header = msg.header
        self.pub_joints.publish(joints)

    # --- services ----------------------------------------------------------------------------

    def on_get_spec(self, request: GetSpec.Request, response: GetSpec.Response):
        response.spec = conversions.spec_to_msg(self.spec)
        response.num_envs = self.num_envs
        return response

    def steps_per_second(self) -> float:
        """Steps per second over the recent steps (the last 200, within 10 s)."""
        now = time.monotonic()
        recent = [t for t in self._step_times if now - t < 10.0]
        return (len(recent) - 1) / (recent[-1] - recent[0]) if len(recent) > 1 and \
            recent[-1] > recent[0] else 0.0

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        episode_id, step = (self.episode_id, self.step) if self.batch is None else \
            self.batch.keys[0]
        values = dict(self.counts, steps_per_second=self.steps_per_second(),
                      episode_id=episode_id, episode_step=step, num_envs=self.num_envs)
        response.keys = list(values)
        response.values = [float(v) for v in values.values()]
        return response

    def destroy_node(self) -> None:
        if self.batch is not None:
            self.batch.close()
        else:
            self.env.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # a ValueError: bad parameters (unknown robot, task, camera, option)
    return run_node(SimBridgeNode, name="sim_bridge", executor=executor_factory(),
                    errors=(ValueError,), args=args)


if __name__ == "__main__":
    sys.exit(main())
