"""Test harness: real rclpy nodes over real DDS, spun in in-process executors (no launch_testing).

Every test session gets a ROS_DOMAIN_ID of its own (held with a lock file, so concurrent sessions
on one machine never share one) and keeps DDS discovery on this host.
"""

from __future__ import annotations

import fcntl
import os
import tempfile

# Before anything imports rclpy: discovery stays on localhost, whoever runs pytest.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")


def _claim_domain_id() -> tuple[int, object]:
    """Lock the first free domain id in 1..100 for this process's lifetime."""
    for domain in range(1, 101):
        path = os.path.join(tempfile.gettempdir(), f"myoe-ros-domain-{domain}.lock")
        handle = open(path, "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        return domain, handle
    raise RuntimeError("no free ROS_DOMAIN_ID in 1..100 (100 test sessions at once?)")


if "MYOE_TEST_DOMAIN_LOCK" not in os.environ:
    _DOMAIN_ID, _DOMAIN_LOCK = _claim_domain_id()
    os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN_ID)
    os.environ["MYOE_TEST_DOMAIN_LOCK"] = "1"  # child processes keep the parent's domain

pytest_plugins = ["ros_harness"]
