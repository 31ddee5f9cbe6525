"""Recorder node: writes the robot-interface topics of one robot to a rosbag2 MCAP bag, one file
per episode (see myoe_agent.bags.writer), with the robot's spec and the episode boundaries in
metadata.yaml, so `ros2 bag info/play`, Foxglove and the converter (bag_to_episodes) read it.

Interfaces (relative names follow the node's namespace, as the robot's do):
  sub  observation (myoe_msgs/Observation)      sub  action (myoe_msgs/Action; `action_topic`)
  sub  joint_states (sensor_msgs/JointState)    sub  camera/<name>/image_raw (if record_cameras)
  cli  get_spec (the robot)
  srv  ~/start_episode, ~/stop_episode (std_srvs/Trigger; boundaries:=service, or stop early)
"""

from __future__ import annotations

import datetime
import sys
from pathlib import Path

from myoe_msgs.msg import Action, Observation
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rclpy.task import Future
from sensor_msgs.msg import Image, JointState
from std_srvs.srv import Trigger

from myoe_agent.bags.metadata import to_bag_qos
from myoe_agent.bags.recording import Recorder, RecorderOptions, bag_custom_data
from myoe_agent.bags.typestore import ACTION, IMAGE, JOINT_STATE, OBSERVATION
from myoe_agent.bags.writer import EpisodeBagWriter
from myoe_robot_interface.params import SpecWaiter, declare
from myoe_robot_interface.run_node import run_node
from myoe_robot_interface.spec import RobotSpec

# Deep reader queues: a recorder that falls behind for a moment must not lose messages (DDS
# drops the oldest unread sample of a full KEEP_LAST queue; 1000 observations are ~12 MB).
STEPS_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


class RecordDemoNode(Node):
    """Records one robot's demonstrations; see the module docstring for its interfaces."""

    def __init__(self, **kwargs) -> None:
        super().__init__("record_demo", **kwargs)
        self.output = declare(self, "output", "", "bag folder to create (empty: "
                              "demo_<task>_<time> in the working directory)")
        boundaries = declare(self, "boundaries", "flags", "flags: episodes follow the robot's "
                             "is_first/is_last; service: ~/start_episode, ~/stop_episode")
        max_episodes = declare(self, "max_episodes", 0, "exit after this many complete "
                               "episodes (0: record until shut down)")
        after = declare(self, "steps_after_success", -1, "end an episode this many steps after "
                        "its first success (-1: at is_last only)")
        delay = declare(self, "close_delay_s", 0.5, "keep an ended episode's file open this "
                        "long for late actions and frames")
        keep = declare(self, "keep_incomplete", True, "list incomplete episodes in the bag "
                       "(the converter reports and skips them)")
        skip = declare(self, "skip_episodes", 0, "leave out the first episodes (lets DDS "
                       "discovery settle before the first recorded action)")
        self.action_topic = declare(self, "action_topic", "action", "where the actions are "
                                    "(e.g. a teach-mode driver's own topic)")
        self.joint_states = declare(self, "record_joint_states", True, "record joint_states")
        self.cameras = declare(self, "record_cameras", False, "also record camera/<name>/"
                               "image_raw (the observation already holds the images)")
        self.compress = declare(self, "compress", True, "zstd-compress the MCAP chunks")
        period = declare(self, "progress_period_s", 2.0, "seconds between progress lines")
        self.options = RecorderOptions(boundaries, after, max_episodes, delay, keep, skip)
        if self.output and Path(self.output).exists() and any(Path(self.output).iterdir()):
            raise ValueError(f"output {self.output!r} exists and is not empty; choose a new "
                             f"bag folder")
        self.recorder: Recorder | None = None
        self.finished = Future()  # done once the bag is closed
        self._logged = 0  # episode summaries logged so far
        self.srv_start = self.create_service(Trigger, "~/start_episode", self._on_start)
        self.srv_stop = self.create_service(Trigger, "~/stop_episode", self._on_stop)
        self.spec_waiter = SpecWaiter(self, "get_spec", self.start)
        self.tmr_tick = self.create_timer(0.1, self._tick)
        self.tmr_progress = self.create_timer(period, self._progress)

    # --- start-up: the robot's spec, then the bag and the subscriptions ---------------------

    def start(self, spec: RobotSpec) -> None:
        """Open the bag for this robot and subscribe to its topics."""
        self.spec = spec
        name = self.output or datetime.datetime.now().strftime(f"demo_{spec.task}_%Y%m%d_%H%M%S")
        topics = {"observation": self.resolve_topic_name("observation"),
                  "action": self.resolve_topic_name(self.action_topic)}
        types = {topics["observation"]: OBSERVATION, topics["action"]: ACTION}
        if self.joint_states:
            types[self.resolve_topic_name("joint_states")] = JOINT_STATE
        if self.cameras:
            for camera in spec.camera_names:
                types[self.resolve_topic_name(f"camera/{camera}/image_raw")] = IMAGE
        qos = {t: [to_bag_qos(i.qos_profile) for i in self.get_publishers_info_by_topic(t)][:1]
               for t in types}
        writer = EpisodeBagWriter(Path(name), types, custom_data=bag_custom_data(spec, topics),
                                  qos=qos, compress=self.compress)
        self.recorder = Recorder(writer, self.options)
        self.topics = topics
        self.sub_obs = self.create_subscription(Observation, "observation", self._on_obs,
                                                STEPS_QOS)
        self.sub_action = self.create_subscription(Action, self.action_topic, self._on_action,
                                                   STEPS_QOS)
        self.sub_other = [self._raw(t, JointState if ty == JOINT_STATE else Image)
                          for t, ty in types.items() if ty in (JOINT_STATE, IMAGE)]
        self.get_logger().info(f"recording {spec.robot}/{spec.task} into {writer.path} "
                               f"({self.options.boundaries} boundaries; topics "
                               f"{', '.join(types)})")

    def _raw(self, topic: str, msg_type):
        return self.create_subscription(
            msg_type, topic, lambda data: self.recorder.on_other(topic, self._now(), data),
            STEPS_QOS, raw=True)

    # --- callbacks -------------------------------------------------------------------------

    def _now(self) -> int:
        return self.get_clock().now().nanoseconds

    def _on_obs(self, msg: Observation) -> None:
        fields = {"episode_id": msg.episode_id, "step": msg.step, "is_first": msg.is_first,
                  "is_last": msg.is_last, "success": msg.success}
        self.recorder.on_observation(fields, self.topics["observation"], self._now(),
                                     serialize_message(msg))

    def _on_action(self, msg: Action) -> None:
        self.recorder.on_action({"episode_id": msg.episode_id, "step": msg.step},
                                self.topics["action"], self._now(), serialize_message(msg))

    def _on_start(self, request, response):
        response.success, response.message = self.recorder.start() if self.recorder else \
            (False, "not recording yet (waiting for the robot's spec)")
        return response

    def _on_stop(self, request, response):
        response.success, response.message = self.recorder.stop(self._now()) \
            if self.recorder else (False, "not recording yet (waiting for the robot's spec)")
        return response

    def _tick(self) -> None:
        if self.recorder is None or self.finished.done():
            return
        self.recorder.tick(self._now())
        for summary in self.recorder.finished[self._logged:]:
            self._logged += 1
            kept = "kept" if summary["complete"] or self.options.keep_incomplete else "dropped"
            self.get_logger().info(
                f"episode {summary['episode_id']}: {summary['observations']} observations, "
                f"success {summary['success']}, end {summary['end']}, "
                f"{'complete' if summary['complete'] else summary['problem']} ({kept})")
        if self.recorder.done:
            self.get_logger().info(f"recorded {self.recorder.complete_episodes} episodes; done")
            self.close()

    def _progress(self) -> None:
        if self.recorder is not None and not self.finished.done():
            self.get_logger().info(self.recorder.progress())

    def close(self) -> None:
        """Finish the bag (an episode in progress is kept, marked incomplete)."""
        if self.recorder is not None and not self.finished.done():
            self.recorder.close()
            self.get_logger().info(f"bag closed: {self.recorder.writer.path} "
                                   f"({self.recorder.progress()})")
        if not self.finished.done():
            self.finished.set_result(True)

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args=None) -> int:
    # a ValueError: bad parameters, or a bag that cannot be written
    return run_node(RecordDemoNode, name="record_demo", until=lambda node: node.finished,
                    errors=(ValueError,), args=args)


if __name__ == "__main__":
    sys.exit(main())
