"""Scripted experts for robosuite Lift and Door (Panda, OSC_POSE delta control).

Both read the named state (`spec.state_names`) and act with robosuite's default Panda
controller: action[:3] moves the end-effector goal by up to 0.05 m per step, action[3:6]
rotates it (axis-angle, up to 0.5 rad), action[6] closes (+1) or opens (-1) the gripper. Each is
a small state machine whose phases advance on what the state shows.
"""

from __future__ import annotations

import numpy as np

from myoe_robot_interface.env_api import Obs, SimEnv
from myoe_sim_bridge.experts.state_reader import StateReader

MAX_DELTA = 0.05   # m per step at action 1 (robosuite's OSC output_max)
MAX_ROT = 0.5      # rad per step at action 1
OPEN, CLOSE = -1.0, 1.0


def move_action(eef: np.ndarray, target: np.ndarray, gripper: float, gain: float = 1.0,
                yaw_rate: float = 0.0) -> np.ndarray:
    """An OSC action that moves the end effector toward `target` (and turns it about z)."""
    action = np.zeros(7, np.float32)
    action[:3] = np.clip(gain * (target - eef) / MAX_DELTA, -1.0, 1.0)
    action[5] = np.clip(yaw_rate / MAX_ROT, -1.0, 1.0)
    action[6] = gripper
    return action


class LiftExpert:
    """Above the cube, down, close, lift 0.2 m."""

    def __init__(self) -> None:
        self._reader: StateReader | None = None
        self._phase = "above"
        self._closed_steps = 0
        self._table_z = 0.0

    def reset(self, env: SimEnv) -> None:
        self._reader = StateReader(env.spec, ("robot0_eef_pos", "cube_pos",
                                              "robot0_gripper_qpos"))
        self._phase = "above"
        self._closed_steps = 0
        self._table_z = None

    def act(self, obs: Obs) -> np.ndarray:
        state = obs["state"]
        eef = self._reader.get(state, "robot0_eef_pos")
        cube = self._reader.get(state, "cube_pos")
        if self._table_z is None:
            self._table_z = cube[2]
        if self._phase == "above":
            target = cube + (0.0, 0.0, 0.08)
            if np.linalg.norm(target - eef) < 0.01:
                self._phase = "down"
            return move_action(eef, target, OPEN)
        if self._phase == "down":
            target = cube + (0.0, 0.0, -0.005)
            if abs(eef[2] - target[2]) < 0.008 and np.linalg.norm(eef[:2] - cube[:2]) < 0.01:
                self._phase = "close"
            return move_action(eef, target, OPEN)
        if self._phase == "close":
            self._closed_steps += 1
            if self._closed_steps >= 10:
                self._phase = "lift"
            return move_action(eef, eef, CLOSE)
        target = np.array([cube[0], cube[1], self._table_z + 0.2])
        return move_action(eef, target, CLOSE)


def quat_to_matrix(quat_xyzw: np.ndarray) -> np.ndarray:
    x, y, z, w = np.asarray(quat_xyzw, np.float64) / np.linalg.norm(quat_xyzw)
    return np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Axis-angle (world frame) that turns `current` into `target` (rotation matrices)."""
    delta = target @ current.T
    angle = np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-6:
        return np.zeros(3)
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0],
                     delta[1, 0] - delta[0, 1]]) / (2.0 * np.sin(angle))
    return axis * angle


def yaw_matrix(yaw: float) -> np.ndarray:
    c, s = np.cos(yaw), np.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


class DoorExpert:
    """Turn the gripper to face the door with the fingers closing vertically, grasp the lever
    handle from the front, press it down to free the latch, then swing the door open along its
    arc about the hinge (found from the closed door's pose)."""

    # the door's geometry (robosuite's door_lock.xml): handle site and hinge in the door frame
    HANDLE_IN_DOOR = np.array([-0.05, -0.10])
    HINGE_IN_DOOR = np.array([0.255, 0.0])
    # gripper pointing along -y (at the door), fingers closing along z
    FACING_DOOR = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])

    LEVER_LENGTH = 0.125  # latch axis to handle site

    def __init__(self, unlatch_angle: float = 1.2, lever_step: float = 0.2,
                 step_angle: float = 0.05) -> None:
        self.unlatch_angle = unlatch_angle
        self.lever_step = lever_step
        self.step_angle = step_angle
        self._reader: StateReader | None = None
        self._phase = "face"
        self._closed_steps = 0
        self._hinge: np.ndarray | None = None

    def reset(self, env: SimEnv) -> None:
        self._reader = StateReader(env.spec, ("robot0_eef_pos", "robot0_eef_quat", "door_pos",
                                              "handle_pos", "hinge_qpos", "handle_qpos"))
        self._phase = "face"
        self._closed_steps = 0
        self._hinge = None

    def _find_hinge(self, door: np.ndarray, handle: np.ndarray) -> np.ndarray:
        """The hinge axis position (x, y) from the closed door's pose."""
        seen = door[:2] - handle[:2]
        local = -self.HANDLE_IN_DOOR
        yaw = np.arctan2(seen[1], seen[0]) - np.arctan2(local[1], local[0])
        return door[:2] + yaw_matrix(yaw)[:2, :2] @ self.HINGE_IN_DOOR

    def _turn(self, eef_rot: np.ndarray, target_rot: np.ndarray, action: np.ndarray
              ) -> tuple[np.ndarray, float]:
        error = rotation_error(target_rot, eef_rot)
        action[3:6] = np.clip(error / MAX_ROT, -1.0, 1.0)
        return action, float(np.linalg.norm(error))

    def act(self, obs: Obs) -> np.ndarray:
        get = self._reader.get
        state = obs["state"]
        eef, handle = get(state, "robot0_eef_pos"), get(state, "handle_pos")
        rot = quat_to_matrix(get(state, "robot0_eef_quat"))
        latch, hinge_angle = get(state, "handle_qpos")[0], get(state, "hinge_qpos")[0]
        if self._hinge is None:
            self._hinge = self._find_hinge(get(state, "door_pos"), handle)
        if self._phase == "face":
            target = handle + (0.0, 0.12, 0.0)
            action, error = self._turn(rot, self.FACING_DOOR, move_action(eef, target, OPEN))
            if error < 0.05 and np.linalg.norm(target - eef) < 0.01:
                self._phase = "reach"
            return action
        if self._phase == "reach":
            action, _ = self._turn(rot, self.FACING_DOOR, move_action(eef, handle, OPEN))
            if np.linalg.norm(handle - eef) < 0.01:
                self._phase = "close"
            return action
        if self._phase == "close":
            self._closed_steps += 1
            if self._closed_steps >= 8:
                self._phase = "unlatch"
            return move_action(eef, eef, CLOSE)
        door_x = np.append(self._hinge - get(state, "door_pos")[:2], 0.0)
        door_x /= np.linalg.norm(door_x)
        lever_axis = np.cross((0.0, 0.0, 1.0), door_x)
        action = move_action(eef, eef, CLOSE)
        if latch < self.unlatch_angle or hinge_angle < 0.05:  # keep the lever pressed down
            turn = self.lever_step if latch < self.unlatch_angle + 0.1 else 0.0
            tangent = -np.sin(latch) * door_x - np.cos(latch) * np.array([0.0, 0.0, 1.0])
            action = move_action(eef, eef + self.LEVER_LENGTH * turn * tangent, CLOSE)
            action[3:6] = np.clip(turn * lever_axis / MAX_ROT, -1.0, 1.0)
        if latch >= self.unlatch_angle:
            self._phase = "open"
            offset = handle[:2] - self._hinge
            goal_xy = self._hinge + yaw_matrix(self.step_angle)[:2, :2] @ offset
            action[:2] += np.clip((goal_xy - handle[:2]) / MAX_DELTA, -1.0, 1.0)
            action[5] += self.step_angle / MAX_ROT
            action[:6] = np.clip(action[:6], -1.0, 1.0)
        return action


EXPERTS = {"Lift": LiftExpert, "Door": DoorExpert}
