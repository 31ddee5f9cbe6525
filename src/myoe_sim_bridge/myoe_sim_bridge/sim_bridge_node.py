"""sim_bridge: a simulator behind the robot interface, in lockstep.

Interfaces (relative names, so a namespace holds one robot):
  pub  observation (myoe_msgs/Observation)      sub  action (myoe_msgs/Action)
  pub  joint_states (sensor_msgs/JointState)    srv  reset (myoe_msgs/Reset)
  pub  camera/<name>/image_raw (rgb8)           srv  get_spec (myoe_msgs/GetSpec)
                                                srv  stats (myoe_msgs/Stats)

At start it builds its envs (an unknown robot or task ends the process with an error naming
the valid ones) and waits for `reset`. It always steps an env_batch.EnvBatch, of one env by
default: then its topics and messages are a hardware driver's, and after an episode's last
observation it waits for the next reset. With `num_envs` N > 1 it steps N environments of the
task in lockstep (episode ids unique across the envs, env i seeded with seed * N + i) over the
batch topics, and an env whose episode has ended starts its next on its own; `get_spec` says
num_envs; joint_states and the camera topics show env 0. With `groups` G > 1 it steps the envs
in G groups, each its own batch, so the simulator steps one while the actor computes another's
actions. The topics, the lockstep and the stale and rejected actions: batch_topics.BatchTopics.
"""

from __future__ import annotations

import collections
import sys
import time

from myoe_msgs.msg import Observation
from myoe_msgs.srv import GetSpec, Reset, Stats
from rclpy.node import Node
from sensor_msgs.msg import Image, JointState

from myoe_robot_interface import conversions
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
        p, options = declare_bridge_params(self)
        self.frame_id, self.num_envs = p.frame_id, p.num_envs
        n = p.num_envs
        self.batch = EnvBatch([make_env(p.robot, p.task, **dict(
            options, seed=EnvBatch.env_seed(options["seed"], i, n))) for i in range(n)],
            auto_restart=n > 1)
        self.env = self.batch.envs[0]
        self.spec = self.env.spec
        self.counts = {"steps": 0, "episodes": 0, "rejected_actions": 0, "stale_actions": 0}
        self._step_times: collections.deque[float] = collections.deque(maxlen=200)

        self.topics = BatchTopics(self, self.batch, p.groups)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_images = {name: self.create_publisher(Image, f"camera/{name}/image_raw", 10)
                           for name in self.spec.camera_names}
        self.srv_reset = self.create_service(Reset, "reset", self.topics.reset)
        self.srv_spec = self.create_service(GetSpec, "get_spec", self.on_get_spec)
        self.srv_stats = self.create_service(Stats, "stats", self.on_stats)
        self.get_logger().info(
            f"{p.robot}/{self.spec.task}: state {self.spec.state_dim}, cameras "
            f"{list(self.spec.camera_names)}, action {self.spec.action_dim}, "
            f"{self.spec.max_episode_steps} steps per episode"
            f"{f', {n} envs in lockstep' if n > 1 else ''}"
            f"{f' in {p.groups} groups' if p.groups > 1 else ''}; waiting for reset")

    # --- episodes ----------------------------------------------------------------------------

    def count_steps(self, steps: int) -> None:
        self.counts["steps"] += steps
        self._step_times.extend([time.monotonic()] * steps)

    def log_episode(self, episode_id: int, steps: int, episode_return: float,
                     success: bool) -> None:
        self.get_logger().info(
            f"episode {episode_id}: {steps} steps, return {episode_return:.1f}, "
            f"{'success' if success else 'no success'} ({self.steps_per_second():.0f} steps/s)")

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
        episode_id, step = self.batch.keys[0]
        values = dict(self.counts, steps_per_second=self.steps_per_second(),
                      episode_id=episode_id, episode_step=step, num_envs=self.num_envs)
        response.keys = list(values)
        response.values = [float(v) for v in values.values()]
        return response

    def destroy_node(self) -> None:
        self.batch.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    # a ValueError: bad parameters (unknown robot, task, camera, option)
    return run_node(SimBridgeNode, name="sim_bridge", executor=executor_factory(),
                    errors=(ValueError,), args=args)


if __name__ == "__main__":
    sys.exit(main())
