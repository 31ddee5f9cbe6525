"""The PincherX-100 physics twin: block picking in MuJoCo with the px100_driver's spec.

Robot `px100_twin`, task `px100-block-picking`. The model (models/px100_block_picking.xml, its
header says where each figure comes from) holds the arm, its XL430 servos, a table and a block.
What the policy sees and does is the driver's (myoe_px100_driver, config/px100.yaml and
config/px100_block_picking.yaml; test_px100_twin compares the two):

  state     the five joints' positions, then their velocities ("waist.position", ...,
            "gripper.velocity"), in the servos' units (4096 ticks per turn, 0.229 rpm)
  action    absolute joint position targets (rad) within the driver's joint limits, through the
            driver's safety layer (`SafetyLimiter`: at most max_velocity / control rate from the
            present position), then each servo's velocity/acceleration profile (xl430_servo)
  rate      one action per second (control_rate_hz 1), 10 actions per episode; the twin is
            lockstep: an action is applied for one period of simulated time, and its effect is
            in the next observation, as through the driver (it writes an action when it arrives)
  reset     the driver's reset pose, the block at a seeded random place in a square of
            +-block_range around (0.17, 0) m (facing the arm, +-0.15 rad of yaw), 0.5 s of
            physics to settle before the first observation
  success   from the physics (px100_grasp.GraspJudge): the block's lowest corner at least
            lift_height above the table while it touches both finger pads, for hold_s
  reward    sparse (the driver's): success - 1; "success": 1 on success, else 0; "dense": minus
            the grasp point's distance to the block, plus 0.5 while both pads touch it, plus the
            lift as a fraction of lift_height while they do, plus 1 on success

The block's position is not in the state (the driver has none): a state-only policy finds it
by touch, a pixel policy sees it in the `front` camera. The scripted expert reads it from the
env (privileged, in process). The driver ends an episode at its first success
(end_on_success); the twin does so with terminate_on_success true (config/px100_twin.yaml).
"""

from __future__ import annotations

import dataclasses
import math
import os

import mujoco
import numpy as np

from myoe_robot_interface.hardware.safety import JointLimits, SafetyLimiter
from myoe_sim_bridge.envs.base import BridgeEnv, JointState
from myoe_sim_bridge.envs.joints import ModelJoints
from myoe_sim_bridge.envs.options import EnvOptions
from myoe_sim_bridge.envs.px100_grasp import GraspJudge
from myoe_sim_bridge.envs.xl430_servo import (
    ACCELERATION_UNIT,
    VELOCITY_UNIT,
    ServoProfiles,
    register_rate,
)

MODEL_FILE = "px100_block_picking.xml"
TASKS = {"px100-block-picking": "pick up the block and lift it"}  # the driver's goal text
# the driver's own figures, mirrored: px100_block_picking.yaml ...
CONTROL_RATE_HZ = 1.0
EPISODE_STEPS = 10
# ... and px100.yaml: max_velocity (the safety layer's speed limit) and the servos' profile
MAX_VELOCITY = (1.5, 1.5, 1.5, 2.0, 3.0)
PROFILE_VELOCITY = 2.0
PROFILE_ACCELERATION = 10.0
JOINT_NAMES = ("waist", "shoulder", "elbow", "wrist_angle", "gripper")  # the servos, bus order
RAD_PER_TICK = 2 * math.pi / 4096
SERVO_DT = 0.02            # the profile advances (and the grasp is judged) every 20 ms
SETTLE_S = 0.5
BLOCK_CENTER = (0.17, 0.0)
BLOCK_YAW_RANGE = 0.15
FINGER_PADS = ("left_pad", "right_pad")


def model_path() -> str:
    """The installed model file (share/myoe_sim_bridge/models)."""
    from ament_index_python.packages import get_package_share_directory

    return os.path.join(get_package_share_directory("myoe_sim_bridge"), "models", MODEL_FILE)


def px100_twin_tasks() -> list[str]:
    return sorted(TASKS)


def state_names(joints: tuple[str, ...]) -> tuple[str, ...]:
    """Positions then velocities, named as the driver's block-picking task names them."""
    return tuple(f"{j}.position" for j in joints) + tuple(f"{j}.velocity" for j in joints)


class Px100TwinEnv(BridgeEnv):
    """Block picking on the PX100 twin (see the module docstring)."""

    robot = "px100_twin"
    default_sim_steps = EPISODE_STEPS

    def __init__(self, task: str, options: EnvOptions, lift_height: float = 0.05,
                 hold_s: float = 2.0, block_range: float = 0.02) -> None:
        super().__init__(task, options)
        if not 0 <= block_range <= 0.05:
            raise ValueError(f"block_range must be in [0, 0.05] m, got {block_range}")
        self.model = mujoco.MjModel.from_xml_path(model_path())
        self.data = mujoco.MjData(self.model)
        self.block_range = float(block_range)
        self._joints = ModelJoints(self.model, JOINT_NAMES)
        actuators = [self.model.actuator(name) for name in JOINT_NAMES]
        lower = np.array([a.ctrlrange[0] for a in actuators])
        upper = np.array([a.ctrlrange[1] for a in actuators])
        self.limits = JointLimits(JOINT_NAMES, lower, upper, np.array(MAX_VELOCITY))
        self.limiter = SafetyLimiter(self.limits, 1.0 / CONTROL_RATE_HZ)
        self.profiles = ServoProfiles(
            register_rate(np.minimum(PROFILE_VELOCITY, MAX_VELOCITY), VELOCITY_UNIT),
            register_rate(np.full(len(JOINT_NAMES), PROFILE_ACCELERATION), ACCELERATION_UNIT))
        self._reset_key = self.model.key("reset").id
        self.reset_pose = np.array(self.model.key_ctrl[self._reset_key], np.float64)
        table = self.model.geom("table")
        self.table_top = float(table.pos[2] + table.size[2])
        self.judge = GraspJudge(self.model, "block", FINGER_PADS, self.table_top,
                                lift_height, hold_s)
        self._block_qpos = self.model.jnt_qposadr[self.model.joint("block").id]
        self._grasp_site = self.model.site("grasp").id
        self._substeps = max(1, round(SERVO_DT / self.model.opt.timestep))
        self._rng = np.random.default_rng(int(options.seed))
        self._sim_reset(None)
        self.spec = dataclasses.replace(
            self._make_spec(action_low=lower, action_high=upper,
                            state_names=state_names(JOINT_NAMES),
                            goal_description=TASKS[task], joint_limits=(lower, upper)),
            control_rate_hz=CONTROL_RATE_HZ)

    # --- the bridge's hooks -------------------------------------------------------------------

    def _sim_reset(self, seed: int | None) -> None:
        if seed is not None:
            self._rng = np.random.default_rng(int(seed))
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._reset_key)
        self.place_random_block()
        self.profiles.start(self.reset_pose)
        self.judge.reset()
        self.run(SETTLE_S)
        self.judge.reset()

    def _sim_step(self, action: np.ndarray) -> tuple[float, bool]:
        target, _ = self.limiter.enforce(action, self._reading()[0])
        self.profiles.set_goal(target)
        self.run(1.0 / CONTROL_RATE_HZ)
        return self.dense_reward(), self.judge.success

    def _sparse_reward(self, success: bool) -> float:
        return float(success) - 1.0  # the driver's (HardwareTask.reward)

    def _state(self) -> np.ndarray:
        position, velocity = self._reading()
        return np.concatenate([position, velocity])

    def _render_scene(self):
        return self.model, self.data

    def _joint_state(self) -> JointState:
        return (JOINT_NAMES, *self._reading())

    # --- physics ------------------------------------------------------------------------------

    def run(self, seconds: float) -> None:
        """Simulate `seconds`: the profiles advance every SERVO_DT, the grasp is judged then."""
        for _ in range(max(1, round(seconds / SERVO_DT))):
            self.data.ctrl[:] = self.profiles.advance(SERVO_DT)
            mujoco.mj_step(self.model, self.data, nstep=self._substeps)
            self.judge.update(self.data, SERVO_DT)

    def _reading(self) -> tuple[np.ndarray, np.ndarray]:
        """Joint positions and velocities as the servos report them (whole ticks and units)."""
        _, position, velocity = self._joints.read(self.data)
        return (np.round(position / RAD_PER_TICK) * RAD_PER_TICK,
                np.round(velocity / VELOCITY_UNIT) * VELOCITY_UNIT)

    def joint_positions_velocities(self) -> tuple[np.ndarray, np.ndarray]:
        """The joints' positions (rad) and velocities (rad/s), as simulated (not quantized)."""
        _, position, velocity = self._joints.read(self.data)
        return np.asarray(position, np.float64), np.asarray(velocity, np.float64)

    def place_random_block(self) -> None:
        """The block at the next seeded place of the reset (see the module docstring)."""
        offset = self._rng.uniform(-self.block_range, self.block_range, 2)
        x, y = BLOCK_CENTER[0] + offset[0], BLOCK_CENTER[1] + offset[1]
        yaw = math.atan2(y, x) + self._rng.uniform(-BLOCK_YAW_RANGE, BLOCK_YAW_RANGE)
        self.place_block((x, y, self.table_top + self.judge.half_size[2]), yaw)

    def place_block(self, position, yaw: float = 0.0) -> None:
        """Put the block's centre at `position` (m), turned by `yaw` about z, at rest."""
        adr = self._block_qpos
        self.data.qpos[adr:adr + 3] = position
        self.data.qpos[adr + 3:adr + 7] = (math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2))
        dof = self.model.jnt_dofadr[self.model.joint("block").id]
        self.data.qvel[dof:dof + 6] = 0.0
        mujoco.mj_forward(self.model, self.data)

    @property
    def block_position(self) -> np.ndarray:
        """Where the block's centre is now (m; privileged: not in the state)."""
        return self.data.xpos[self.model.body("block").id].copy()

    @property
    def block_yaw(self) -> float:
        """The block's turn about the vertical (rad)."""
        w, x, y, z = self.data.xquat[self.model.body("block").id]
        return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))

    def dense_reward(self) -> float:
        """The shaped reward of the module docstring, at the present state."""
        reach = float(np.linalg.norm(self.data.site_xpos[self._grasp_site]
                                     - self.block_position))
        both = all(self.judge.touching(self.data))
        lift = min(max(self.judge.lift(self.data), 0.0) / self.judge.lift_height, 1.0)
        return -reach + (0.5 + lift if both else 0.0) + float(self.judge.success)
