"""Replay server node (`ros2 run myoe_agent replay_server`): the single owner of experience.

  srv  replay/insert (myoe_msgs/InsertChunk)    accepted only once the chunk is on disk
  srv  replay/sample (myoe_msgs/Sample)         [B, T, ...] per column, plus rho, valid, ...
  srv  replay/may_insert (myoe_msgs/MayInsert)  the ratio's insert side: holds simulated actors
  srv  replay/stats  (myoe_msgs/Stats)          core.replay.server.STAT_KEYS
  cli  <robot_namespace>/get_spec               unless spec_file is given

The services appear once the robot's spec is known and the directory is loaded. A sample
request waits for the rate limiter up to min(timeout_s, max_sample_wait_s): the node runs in a
MultiThreadedExecutor with sampling, inserting, may_insert and stats in separate mutually
exclusive callback groups, so inserts (which release a waiting sample), samples (which release
a waiting actor) and stats are served meanwhile.
Everything else is core.replay.ReplayService; see its docstring.
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

from myoe_msgs.srv import InsertChunk, MayInsert, Sample, Stats
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.task import Future

from myoe_agent import tensor_conversions
from myoe_agent.core.data.labels import LabelConfig
from myoe_agent.core.replay import Chunk, ReplayConfig, ReplayError, ReplayService
from myoe_robot_interface import params
from myoe_robot_interface.params import declare_settings
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.settings import setting
from myoe_robot_interface.spec import RobotSpec


@dataclasses.dataclass(frozen=True)
class ReplayNodeSettings:
    """The node's own parameters (the replay's are core.replay.ReplayConfig's fields, the
    labels' core.data.labels.LabelConfig's as label_<field>; demo_paths is a string array)."""

    directory: str = setting("runs/default/replay", "replay storage directory (created; "
                             "relative paths from the working directory)")
    spec_file: str = setting("", "RobotSpec JSON instead of asking get_spec")
    robot_namespace: str = setting("", "namespace of the robot whose get_spec gives the spec")


class ReplayServerNode(Node):
    """See the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__("replay_server", **kwargs)
        s = declare_settings(self, ReplayNodeSettings)
        self.directory = s.directory
        self.demo_paths = self.declare_parameter(
            "demo_paths", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
                description="expert episode files or directories, loaded at every start",
                read_only=True)).value or []
        self.config = declare_settings(self, ReplayConfig,
                                       labels=declare_settings(self, LabelConfig, "label_"))
        self.finished = Future()  # done with False when the server cannot start
        self.failed: str | None = None
        self.service: ReplayService | None = None
        self.grp_insert = MutuallyExclusiveCallbackGroup()
        self.grp_sample = MutuallyExclusiveCallbackGroup()
        self.grp_stats = MutuallyExclusiveCallbackGroup()
        self.grp_hold = MutuallyExclusiveCallbackGroup()
        if s.spec_file:
            try:
                spec = read_spec_file(s.spec_file)
            except ValueError as err:
                self.fail(str(err))
            else:
                self.start(spec)
        else:
            ns = s.robot_namespace
            service = f"{ns.rstrip('/')}/get_spec" if ns else "get_spec"
            self.spec_waiter = params.SpecWaiter(self, service, self.start,
                                                 callback_group=self.grp_stats)

    def start(self, spec: RobotSpec) -> None:
        """Load the directory and the demos, then offer the services."""
        self.get_logger().info(f"replay for {spec.robot}/{spec.task} in {self.directory}")
        try:
            self.service = ReplayService(spec, self.directory, self.config, self.demo_paths,
                                         logger=self.get_logger())
        except (ReplayError, ValueError, OSError) as err:
            self.fail(str(err))
            return
        self.srv_insert = self.create_service(InsertChunk, "replay/insert", self.on_insert,
                                              callback_group=self.grp_insert)
        self.srv_sample = self.create_service(Sample, "replay/sample", self.on_sample,
                                              callback_group=self.grp_sample)
        self.srv_stats = self.create_service(Stats, "replay/stats", self.on_stats,
                                             callback_group=self.grp_stats)
        self.srv_may_insert = self.create_service(MayInsert, "replay/may_insert",
                                                  self.on_may_insert,
                                                  callback_group=self.grp_hold)
        stats = self.service.stats()
        self.get_logger().info(f"serving {stats['episodes']:.0f} episodes "
                               f"({stats['steps']:.0f} steps, {stats['expert_episodes']:.0f} "
                               f"expert) on replay/insert, replay/sample, replay/may_insert, "
                               f"replay/stats")

    def fail(self, reason: str) -> None:
        self.failed = f"the replay server cannot start: {reason}"
        self.get_logger().fatal(self.failed)
        self.finished.set_result(False)

    def on_insert(self, request: InsertChunk.Request, response: InsertChunk.Response):
        msg = request.chunk
        try:
            columns = tensor_conversions.chunk_to_episode(msg)
        except tensor_conversions.ConversionError as err:
            result = self.service.refuse_undecodable(msg.source, msg.episode_id,
                                                     msg.chunk_index, str(err))
        else:
            result = self.service.insert(Chunk(columns, msg.source, msg.episode_id,
                                               msg.chunk_index, msg.is_final, msg.is_expert,
                                               msg.mode))
        response.accepted, response.message = result.accepted, result.message
        response.stored_steps = result.stored_steps
        return response

    def on_sample(self, request: Sample.Request, response: Sample.Response):
        result = self.service.sample(request.table, request.batch_size,
                                     request.sequence_length, request.timeout_s)
        response.ready, response.message = result.ready, result.message
        if result.ready:
            response.batch.header.stamp = self.get_clock().now().to_msg()
            response.batch.tensors = tensor_conversions.arrays_to_tensors(result.sequences.columns)
        return response

    def on_may_insert(self, request: MayInsert.Request, response: MayInsert.Response):
        response.allowed, response.message = self.service.may_insert(request.timeout_s)
        return response

    def on_stats(self, request: Stats.Request, response: Stats.Response):
        stats = self.service.stats()
        response.keys, response.values = list(stats), [float(v) for v in stats.values()]
        return response


def read_spec_file(path: str) -> RobotSpec:
    """A RobotSpec from JSON (RobotSpec.to_dict()), with an error that names the file."""
    try:
        return RobotSpec.from_dict(json.loads(Path(path).expanduser().read_text()))
    except (OSError, ValueError, TypeError) as err:
        raise ValueError(f"spec_file {path} is not a readable RobotSpec JSON: {err}") from None


def main(args=None) -> int:
    return run_node(ReplayServerNode, name="replay_server",
                    executor=lambda: MultiThreadedExecutor(num_threads=4),
                    until=lambda node: node.finished, failure=lambda node: node.failed,
                    args=args)


if __name__ == "__main__":
    sys.exit(main())
