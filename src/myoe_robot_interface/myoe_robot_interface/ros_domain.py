"""A ROS_DOMAIN_ID of one's own, so runs on one machine never hear each other.

Two learning graphs on one DDS domain cross-talk: an actor takes the other graph's observations,
a replay server gets the other actor's episodes. Tests, the evaluation protocol (and so the
main job and sweeps) and the benchmarks therefore each claim a free domain id: a lock file per
id, held for the claiming process's lifetime, which its child processes inherit through the
environment.
"""

from __future__ import annotations

import fcntl
import os
import tempfile
from typing import IO

_held: list[IO] = []  # the claimed locks stay open (and held) until the process exits


def claim_domain_id(first: int = 1, last: int = 100) -> int:
    """Lock the first free id in first..last, set ROS_DOMAIN_ID to it, and return it. A process
    that already claimed one (or inherited a claim from its parent) keeps that one."""
    if os.environ.get("MYOE_DOMAIN_CLAIMED") == os.environ.get("ROS_DOMAIN_ID", "-"):
        return int(os.environ["ROS_DOMAIN_ID"])
    domain = claim_another_domain_id(first, last)
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ["MYOE_DOMAIN_CLAIMED"] = str(domain)
    return domain


def claim_another_domain_id(first: int = 1, last: int = 100) -> int:
    """Lock the first free id in first..last for this process's lifetime and return it, leaving
    the environment as it is (for a child process to be given: a sweep's side-by-side cells)."""
    for domain in range(first, last + 1):
        path = os.path.join(tempfile.gettempdir(), f"myoe-ros-domain-{domain}.lock")
        handle = open(path, "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            handle.close()
            continue
        _held.append(handle)
        return domain
    raise RuntimeError(f"no free ROS_DOMAIN_ID in {first}..{last}: that many MYOE runs at once?")
