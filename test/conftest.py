"""Test harness: real rclpy nodes over real DDS, spun in in-process executors (no launch_testing).

Every test session gets a ROS_DOMAIN_ID of its own (held with a lock file, so concurrent sessions
and runs on one machine never share one) and keeps DDS discovery on this host.
"""

from __future__ import annotations

import os

# Before anything imports rclpy: discovery stays on localhost, whoever runs pytest.
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("MUJOCO_GL", "egl")


import pytest  # noqa: E402

from myoe_robot_interface.ros_domain import claim_domain_id  # noqa: E402 (after the environment)

claim_domain_id()  # this session's own domain; child processes inherit it

pytest_plugins = ["ros_harness"]


@pytest.fixture(autouse=True, scope="session")
def one_torch_thread():
    """Small models on a shared 2-core machine run fastest, and steadiest, on one torch thread
    (as the nodes do: their torch_threads parameter); a second busy-waiting thread stalls
    whenever another process holds the cores. Without torch (the drivers' tests on a robot
    computer: test_no_torch.py) there is nothing to set."""
    try:
        import torch
    except ImportError:
        yield
        return

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    # torch imports torch._dynamo (and probes triton) lazily, at the first optimiser: do it here,
    # once, on the main thread; two in-process nodes doing it at once crashed the interpreter
    param = torch.nn.Parameter(torch.zeros(1))
    param.grad = torch.zeros(1)
    torch.optim.Adam([param]).step()
    yield
    torch.set_num_threads(threads)
