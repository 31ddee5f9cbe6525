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
episode ids unique across the envs, env i seeded with seed * N + i) and talks batches instead:
  pub  observation_batch (myoe_msgs/ObservationBatch)   sub  action_batch (myoe_msgs/ActionBatch)
`reset` starts an episode in every env (answering with env 0's first observation) and
publishes the batch; an action batch that answers every env's current (episode_id, step) steps
them all, where an env whose episode has just ended starts its next one on its own instead;
one wrong-size or non-finite action rejects the whole batch. `get_spec` says num_envs;
joint_states and the camera topics show env 0. With N = 1 (the default) nothing of this
exists: the same topics and messages as a hardware driver's.
"""

from __future__ import annotations

import collections
import sys
import time

from myoe_msgs.msg import Action, ActionBatch, Observation, ObservationBatch
from myoe_msgs.srv import GetSpec, Reset, Stats
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import Image, JointState

from myoe_robot_interface import conversions, params, qos
from myoe_robot_interface.executors import executor_factory
from myoe_robot_interface.run_node import run_node
from myoe_sim_bridge.env_batch import EnvBatch
from myoe_sim_bridge.envs.registry import ROBOT_OPTIONS, make_env


class SimBridgeNode(Node):
    """One simulated robot; see the module docstring for its interfaces."""

    def __init__(self, **kwargs) -> None:
        super().__init__("sim_bridge", **kwargs)
        robot = params.declare(self, "robot", "metaworld",
                               "metaworld | robosuite | kitchen | pointmass")
        task = params.declare(self, "task", "button-press-v3", "task name of the robot")
        options = {
            "seed": params.declare(self, "seed", 0, "seed of the simulator's randomness"),
            "max_episode_steps": params.declare(
                self, "max_episode_steps", 0, "actions per episode (0: the simulator's "
                "default: Meta-World 500, robosuite 1000, Kitchen 280 simulator steps)"),
            "action_repeat": params.declare(self, "action_repeat", 1, "simulator steps per "
                                            "action (reward summed, success if any)"),
            "cameras": self._declare_cameras(),
            "image_size": params.declare(self, "image_size", 64, "square image size (pixels)"),
            "use_state": params.declare(self, "use_state", True, "send the state vector"),
            "action_noise": params.declare(self, "action_noise", True, "Kitchen: robot and "
                                           "object noise with the reference's ratios"),
            "reward": params.declare(self, "reward", "sparse", "sparse (the paper's: "
                                     "Meta-World success - 1, else success) | success | dense"),
            "terminate_on_success": params.declare(self, "terminate_on_success", False,
                                                   "end the episode at the first success"),
        }
        for name, default in ROBOT_OPTIONS.get(robot, {}).items():
            options[name] = params.declare(self, name, default, f"{robot} option")
        self.frame_id = params.declare(self, "frame_id", robot, "header frame_id")
        self.num_envs = params.declare(self, "num_envs", 1, "environments stepped in lockstep "
                                       "(> 1: ObservationBatch/ActionBatch topics)")
        if self.num_envs < 1:
            raise ValueError(f"num_envs must be at least 1, got {self.num_envs}")

        n = self.num_envs
        self.batch = None if n == 1 else EnvBatch([
            make_env(robot, task, **dict(options, seed=EnvBatch.env_seed(options["seed"], i, n)))
            for i in range(n)])
        self.env = make_env(robot, task, **options) if n == 1 else self.batch.envs[0]
        self.spec = self.env.spec
        self.episode_id, self.step = 0, 0
        self.running = False
        self._last_msg: Observation | None = None
        self._return = 0.0
        self._succeeded = False
        self.counts = {"steps": 0, "episodes": 0, "rejected_actions": 0, "stale_actions": 0}
        self._step_times: collections.deque[float] = collections.deque(maxlen=200)

        if self.batch is None:
            self.pub_obs = self.create_publisher(Observation, "observation", qos.STEPS)
            self.sub_action = self.create_subscription(Action, "action", self.on_action,
                                                       qos.STEPS)
        else:
            self.pub_batch = self.create_publisher(ObservationBatch, "observation_batch",
                                                   qos.STEPS)
            self.sub_batch = self.create_subscription(ActionBatch, "action_batch",
                                                      self.on_action_batch, qos.STEPS)
        self.pub_joints = self.create_publisher(JointState, "joint_states", 10)
        self.pub_images = {name: self.create_publisher(Image, f"camera/{name}/image_raw", 10)
                           for name in self.spec.camera_names}
        self.srv_reset = self.create_service(Reset, "reset", self.on_reset)
        self.srv_spec = self.create_service(GetSpec, "get_spec", self.on_get_spec)
        self.srv_stats = self.create_service(Stats, "stats", self.on_stats)
        self.get_logger().info(
            f"{robot}/{self.spec.task}: state {self.spec.state_dim}, cameras "
            f"{list(self.spec.camera_names)}, action {self.spec.action_dim}, "
            f"{self.spec.max_episode_steps} steps per episode"
            f"{f', {n} envs in lockstep' if n > 1 else ''}; waiting for reset")

    def _declare_cameras(self) -> tuple[str, ...]:
        descriptor = ParameterDescriptor(description="camera names (none: state only, no "
                                         "rendering)", read_only=True)
        value = self.declare_parameter("cameras", Parameter.Type.STRING_ARRAY,
                                       descriptor).value
        return tuple(name for name in (value or []) if name)

    # --- episodes ----------------------------------------------------------------------------

    def on_reset(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        if self.batch is not None:
            return self._reset_batch(request, response)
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
        self.counts["steps"] += 1
        self._step_times.append(time.monotonic())
        self._return += float(obs["reward"])
        self._succeeded = self._succeeded or bool(obs["success"])
        self._publish(obs)
        if obs["is_last"]:
            self._finish_episode()

    # --- N envs --------------------------------------------------------------------------------

    def _reset_batch(self, request: Reset.Request, response: Reset.Response) -> Reset.Response:
        batch = self.batch
        if batch.running:
            obs, finished = batch.interrupt()
            self._publish_batch(obs)
            for done in finished:
                self._log_episode(done.episode_id, done.steps, done.episode_return, done.success)
        try:
            obs = batch.reset(None if request.seed < 0 else int(request.seed))
        except Exception as err:  # a simulator failure is the caller's to see, not a crash
            response.success, response.message = False, f"reset failed: {err}"
            self.get_logger().error(response.message)
            return response
        response.observation = self._publish_batch(obs)
        response.success = True
        response.message = f"episodes {batch.episode_ids[0]}-{batch.episode_ids[-1]}"
        return response

    def on_action_batch(self, msg: ActionBatch) -> None:
        batch = self.batch
        try:
            if len(msg.actions) != len(batch):
                raise conversions.ConversionError(f"{len(msg.actions)} actions for "
                                                  f"{len(batch)} envs")
            values = [conversions.action_to_array(a, self.spec.action_dim) for a in msg.actions]
        except conversions.ConversionError as err:
            self.counts["rejected_actions"] += 1
            self.get_logger().error(f"action batch rejected: {err}")
            return
        if not batch.running or [(a.episode_id, a.step) for a in msg.actions] != batch.keys:
            self.counts["stale_actions"] += 1
            return
        obs, finished = batch.step([self.spec.clip_action(v) for v in values])
        stepped = sum(1 for o in obs if not o["is_first"])
        self.counts["steps"] += stepped
        now = time.monotonic()
        self._step_times.extend([now] * stepped)
        self._publish_batch(obs)
        for done in finished:
            self.counts["episodes"] += 1
            self._log_episode(done.episode_id, done.steps, done.episode_return, done.success)

    def _publish_batch(self, observations: list[dict]) -> Observation:
        """Publish the N observations as one ObservationBatch (env 0's joints and images on
        their own topics); returns env 0's Observation."""
        stamp = conversions.stamp_now(self.get_clock())
        msg = ObservationBatch()
        msg.header.stamp, msg.header.frame_id = stamp, self.frame_id
        msg.observations = [conversions.make_observation(
            obs, episode_id=episode_id, step=step, stamp=stamp, frame_id=self.frame_id)
            for obs, (episode_id, step) in zip(observations, self.batch.keys)]
        self.pub_batch.publish(msg)
        self._publish_env0(msg.observations[0])
        return msg.observations[0]

    def _finish_episode(self) -> None:
        self.running = False
        self.counts["episodes"] += 1
        self._log_episode(self.episode_id, self.step, self._return, self._succeeded)

    def _log_episode(self, episode_id: int, steps: int, episode_return: float,
                     success: bool) -> None:
        self.get_logger().info(
            f"episode {episode_id}: {steps} steps, return {episode_return:.1f}, "
            f"{'success' if success else 'no success'} ({self.steps_per_second():.0f} steps/s)")

    def _publish(self, obs: dict) -> Observation:
        stamp = conversions.stamp_now(self.get_clock())
        msg = conversions.make_observation(obs, episode_id=self.episode_id, step=self.step,
                                           stamp=stamp, frame_id=self.frame_id)
        self.pub_obs.publish(msg)
        self._publish_env0(msg)
        self._last_msg = msg
        return msg

    def _publish_env0(self, msg: Observation) -> None:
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
