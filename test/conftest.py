"""Test harness: real rclpy nodes over real DDS, spun in in-process executors (no launch_testing).

Every test session gets a ROS_DOMAIN_ID of its own (held with a lock file, so concurrent sessions
and runs on one machine never share one) and keeps DDS discovery on this host.
"""

from __future__ import annotations

import os

# Before anything imports rclpy: discovery stays on localhost, whoever runs pytest.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")


from myoe_agent.ros_domain import claim_domain_id  # noqa: E402 (after the environment)

claim_domain_id()  # this session's own domain; child processes inherit it

pytest_plugins = ["ros_harness"]
