"""Kinematics of the Franka Kitchen scene for scripted experts: where the gripper is, where a
handle is, and the joint-velocity action that moves the gripper toward a pose.

The expert keeps its own copy of the kitchen's MjModel and poses it from the observed state
(robot and object joint positions), so it needs nothing beyond the observation. Kitchen actions
are joint velocities in [-1, 1] (x2 rad/s), integrated over one 0.08 s step into position
targets; the action for a Cartesian motion comes from damped least squares on the site
Jacobian, with a pull toward a rest posture in the Jacobian's null space, plus the offset
that lets the position servos carry the arm's weight (the model has no gravity compensation).
"""

from __future__ import annotations

import os

import mujoco
import numpy as np

ARM_DOF = 7
STEP_RADIANS = 2.0 * 0.08   # joint motion per step at action 1 (act_rng 2 rad/s, dt 0.08 s)
GRASP_OFFSET = 0.025        # from the end_effector site to between the finger pads (m)
# state layout of FrankaKitchen-v1: robot qpos 9, robot qvel 9, object qpos 21, object qvel 20
ROBOT_QPOS, OBJECT_QPOS = slice(0, 9), slice(18, 39)
# gripper orientations (columns: the site's x, y = finger closing axis, z = pointing axis)
FORWARD = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [1.0, 0.0, 0.0]])      # fingers along x
FORWARD_ROLLED = np.array([[-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]])  # along z


def kitchen_model_path() -> str:
    import gymnasium_robotics
    return os.path.join(os.path.dirname(gymnasium_robotics.__file__), "envs", "assets",
                        "kitchen_franka", "kitchen_assets", "kitchen_env_model.xml")


def rotation_error(target: np.ndarray, current: np.ndarray) -> np.ndarray:
    """Axis-angle (world frame) that turns rotation matrix `current` into `target`."""
    delta = target @ current.T
    angle = np.arccos(np.clip((np.trace(delta) - 1.0) / 2.0, -1.0, 1.0))
    if angle < 1e-6:
        return np.zeros(3)
    if angle > np.pi - 1e-3:  # half turn: the axis is the eigenvector of eigenvalue 1
        values, vectors = np.linalg.eigh((delta + delta.T) / 2.0)
        return vectors[:, np.argmax(values)] * angle
    axis = np.array([delta[2, 1] - delta[1, 2], delta[0, 2] - delta[2, 0],
                     delta[1, 0] - delta[0, 1]]) / (2.0 * np.sin(angle))
    return axis * angle


class FrankaKinematics:
    """The kitchen scene posed from an observed state; Cartesian moves as joint actions."""

    def __init__(self, max_step: float = 0.03, max_turn: float = 0.15,
                 damping: float = 0.05, posture_gain: float = 0.05) -> None:
        self.model = mujoco.MjModel.from_xml_path(kitchen_model_path())
        self.data = mujoco.MjData(self.model)
        self.max_step, self.max_turn = max_step, max_turn
        self.damping, self.posture_gain = damping, posture_gain
        self._site = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_SITE, "end_effector")
        self._servo_gain = self.model.actuator_gainprm[:ARM_DOF, 0].copy()
        ranges = self.model.jnt_range[:ARM_DOF]
        self._lower, self._upper = ranges[:, 0] + 0.05, ranges[:, 1] - 0.05
        self.rest = None

    def update(self, state: np.ndarray) -> None:
        """Pose the scene as the observed state says."""
        state = np.asarray(state, np.float64)
        self.data.qpos[:9] = state[ROBOT_QPOS]
        self.data.qpos[9:] = state[OBJECT_QPOS]
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)
        if self.rest is None:
            self.rest = np.clip(self.data.qpos[:ARM_DOF], self._lower + 0.2, self._upper - 0.2)

    def site(self, name: str) -> np.ndarray:
        return self.data.site(name).xpos.copy()

    def body(self, name: str) -> np.ndarray:
        return self.data.body(name).xpos.copy()

    def body_yaw(self, name: str) -> float:
        """Rotation of a body about the vertical axis."""
        rot = self.data.body(name).xmat.reshape(3, 3)
        return float(np.arctan2(rot[1, 0], rot[0, 0]))

    def qpos(self, joint: str) -> float:
        return float(self.data.joint(joint).qpos[0])

    def gripper_rotation(self) -> np.ndarray:
        return self.data.site_xmat[self._site].reshape(3, 3).copy()

    def grasp_point(self) -> np.ndarray:
        """Between the finger pads."""
        rot = self.gripper_rotation()
        return self.data.site_xpos[self._site] + GRASP_OFFSET * rot[:, 2]

    def finger_opening(self) -> float:
        return float(self.data.qpos[7] + self.data.qpos[8])

    def _limited_step(self, jac: np.ndarray, twist: np.ndarray) -> np.ndarray:
        """Damped least-squares joint step for `twist`, with a null-space pull toward the rest
        posture; joints that would leave their range are frozen and the rest re-solved."""
        q = self.data.qpos[:ARM_DOF]
        free = np.ones(ARM_DOF)
        for _ in range(ARM_DOF):
            jac_free = jac * free
            inverse = jac_free.T @ np.linalg.inv(jac_free @ jac_free.T
                                                 + self.damping ** 2 * np.eye(len(twist)))
            null = (np.eye(ARM_DOF) - inverse @ jac_free) * free
            dq = inverse @ twist + null @ (self.posture_gain * (self.rest - q))
            after = q + dq
            leaving = ((after < self._lower) & (dq < 0)) | ((after > self._upper) & (dq > 0))
            if not leaving.any():
                break
            free[leaving] = 0.0
        return dq * free

    def gravity_offset(self) -> np.ndarray:
        """Joint offsets that make the position servos hold the arm against gravity."""
        bias = np.zeros(self.model.nv)
        mujoco.mj_rne(self.model, self.data, 0, bias)  # at rest: gravity only
        return bias[:ARM_DOF] / self._servo_gain

    def action(self, target: np.ndarray, rotation: np.ndarray, gripper: float,
               free_axis: np.ndarray | None = None) -> np.ndarray:
        """The 9-d action moving the grasp point toward `target` and the gripper toward
        `rotation`; gripper +1 opens, -1 closes. Turning about `free_axis` (world; e.g. the
        axis of a round handle in the fingers) is left to the arm."""
        move = np.asarray(target, np.float64) - self.grasp_point()
        move *= min(1.0, self.max_step / max(np.linalg.norm(move), 1e-9))
        turn = rotation_error(rotation, self.gripper_rotation())
        turn *= min(1.0, self.max_turn / max(np.linalg.norm(turn), 1e-9))
        jac_pos = np.zeros((3, self.model.nv))
        jac_rot = np.zeros((3, self.model.nv))
        mujoco.mj_jacSite(self.model, self.data, jac_pos, jac_rot, self._site)
        # the grasp point is offset from the site along its z axis
        offset = GRASP_OFFSET * self.gripper_rotation()[:, 2]
        jac_pos = jac_pos - np.cross(offset, jac_rot.T).T
        if free_axis is not None:  # keep only the turning across the free axis
            axis = np.asarray(free_axis, np.float64) / np.linalg.norm(free_axis)
            basis = np.linalg.svd(np.eye(3) - np.outer(axis, axis))[0][:, :2]
            jac_rot, turn = basis.T @ jac_rot, basis.T @ turn
        jac = np.vstack([jac_pos, jac_rot])[:, :ARM_DOF]
        dq = self._limited_step(jac, np.concatenate([move, turn]))
        action = np.zeros(9, np.float32)
        action[:ARM_DOF] = (dq + self.gravity_offset()) / STEP_RADIANS
        peak = np.abs(action[:ARM_DOF]).max()
        if peak > 1.0:
            action[:ARM_DOF] /= peak
        action[7:] = gripper
        return action
