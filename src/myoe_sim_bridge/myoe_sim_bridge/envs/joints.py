"""The arm's joints in a MuJoCo model: names, limits, and their positions and velocities."""

from __future__ import annotations

from collections.abc import Sequence

import mujoco
import numpy as np


class ModelJoints:
    """Selected hinge/slide joints of a model, read from an MjData."""

    def __init__(self, model: mujoco.MjModel, names: Sequence[str]) -> None:
        ids = []
        for name in names:
            joint_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint_id < 0:
                raise ValueError(f"the model has no joint {name!r}")
            if model.jnt_type[joint_id] not in (mujoco.mjtJoint.mjJNT_HINGE,
                                                mujoco.mjtJoint.mjJNT_SLIDE):
                raise ValueError(f"joint {name!r} is not a hinge or slide joint")
            ids.append(joint_id)
        self.names = tuple(names)
        self.qpos_adr = np.array([model.jnt_qposadr[i] for i in ids], np.int64)
        self.dof_adr = np.array([model.jnt_dofadr[i] for i in ids], np.int64)
        limited = np.array([bool(model.jnt_limited[i]) for i in ids])
        ranges = np.array([model.jnt_range[i] for i in ids], np.float64).reshape(-1, 2)
        self.lower = np.where(limited, ranges[:, 0], -np.inf)
        self.upper = np.where(limited, ranges[:, 1], np.inf)

    def read(self, data: mujoco.MjData) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        return self.names, data.qpos[self.qpos_adr].copy(), data.qvel[self.dof_adr].copy()


def joints_with_prefix(model: mujoco.MjModel, prefixes: Sequence[str]) -> list[str]:
    """Names of the model's joints that start with one of `prefixes`, in model order."""
    names = [model.joint(i).name for i in range(model.njnt)]
    return [name for name in names if name.startswith(tuple(prefixes))]
