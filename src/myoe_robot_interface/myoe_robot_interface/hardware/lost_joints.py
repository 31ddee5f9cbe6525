"""Joints a driver's read cannot reach, without ROS: a servo unplugged (the PX100's others read
on), or the whole arm silent on a port that is still there (the 7Bot). The episode machine
(`episode_phases.EpisodeMachine`) hands each reading here.

While a joint is lost its joint state is NaN (never its last value presented as fresh), the
running episode ends as a failure, the other joints hold where they are, a reset is refused
and an ERROR diagnostic names it. When the backend says every lost joint answers again
(`JointReading.back`) for `rearm_after_reads` reads in a row, or at a call of the `rearm`
service, the backend re-arms them (settings restored, the goal at the present position, then
torque on: no jump) and the machine holds the position read right after; then a reset starts
the next episode. A link that is gone (the port itself) is a FAULT instead, as before.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from myoe_robot_interface.hardware.backend import JointReading


class LostJoints:
    def __init__(self, machine: Any) -> None:
        self.m = machine
        self.lost: tuple[int, ...] = ()
        self.clean = 0  # reads in a row in which every lost joint answered
        self._good: np.ndarray | None = None  # the last position read of every joint

    def names(self, joints) -> str:
        return ", ".join(self.m.backend.limits.names[j] for j in joints)

    def filled(self, reading: JointReading) -> JointReading:
        """The reading for the machine's own use (holds, the episode's last state): a lost
        joint at its last position read, 0 velocity and effort. What is published is the
        reading as read."""
        if not reading.lost:
            self._good = reading.position.copy()
            return reading
        position = reading.position.copy()
        where = list(reading.lost)
        position[where] = 0.0 if self._good is None else self._good[where]
        return dataclasses.replace(reading, position=position,
                                   velocity=np.nan_to_num(reading.velocity),
                                   effort=np.nan_to_num(reading.effort))

    def update(self, reading: JointReading) -> None:
        """After each read: a new loss ends the episode and is said; lost joints that answer
        again are re-armed after rearm_after_reads clean reads (0: only by rearm())."""
        m = self.m
        new = sorted(set(reading.lost) - set(self.lost))
        self.lost = tuple(reading.lost)
        if new:
            m.end_running_episode(f"lost {self.names(new)}", failed=True)
            after = m.settings.rearm_after_reads
            m.log.error(f"lost {self.names(new)}: no answer ({m.backend.health()[1]}); their "
                        "joint states are NaN, the other joints hold where they are, resets "
                        "are refused; "
                        + (f"they are re-armed after {after} reads in which they answer again"
                           if after else "call rearm once they answer again"))
            m.outputs.publish_diagnostics()
        if not self.lost:
            self.clean = 0
            return
        self.clean = self.clean + 1 if set(reading.back) >= set(self.lost) else 0
        after = m.settings.rearm_after_reads
        if after and self.clean >= after:
            self.rearm(f"they answered {after} reads in a row")

    def rearm(self, why: str) -> tuple[bool, str]:
        """Re-arm the lost joints that answer again; (all of them back, what happened)."""
        m = self.m
        if not self.lost:
            return True, "no joint is lost"
        with m.lock:
            ok, joints = m.io(m.backend.rearm)
            if not ok:
                return False, f"re-arm failed: {m.fault_message}"
            ok, reading = m.io(m.backend.read)
            if ok:
                self.lost = tuple(reading.lost)
                m.last_reading = self.filled(reading)
                m.hold(m.last_reading.position)  # what is there now, not a target from before
        self.clean = 0
        if joints:
            m.log.info(f"re-armed {self.names(joints)} ({why}): settings restored, the goal at "
                       "the present position, then torque on")
            m.outputs.publish_diagnostics()
        if self.lost:
            return False, f"{self.names(self.lost)} still do not answer"
        return True, f"re-armed {self.names(joints)}; a reset starts the next episode"
