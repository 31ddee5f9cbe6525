"""Scripted experts for the four Franka Kitchen tasks of the paper.

Each is a short sequence of phases over the kitchen's own geometry (handle sites, hinge axes),
posed from the observation by `FrankaKinematics`: reach in front of a handle, grasp it, then
pull or slide it along the path its joint allows; the light switch is pushed sideways, the
kettle is lifted by its handle, carried to the top left burner and set down.
"""

from __future__ import annotations

import numpy as np

from myoe_robot_interface.env_api import Obs, SimEnv
from myoe_sim_bridge.experts.franka_kinematics import FORWARD, FORWARD_ROLLED, FrankaKinematics

OPEN, CLOSE = 1.0, -1.0
UP = np.array([0.0, 0.0, 1.0])


def yaw(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rotate_about(point: np.ndarray, pivot: np.ndarray, angle: float) -> np.ndarray:
    """`point` turned by `angle` about the vertical axis through `pivot`."""
    out = np.array(point, np.float64)
    out[:2] = pivot[:2] + yaw(angle)[:2, :2] @ (out[:2] - pivot[:2])
    return out


class KitchenExpert:
    """Phases in order; each phase returns an action and whether it is done."""

    phases: tuple[str, ...] = ()

    def __init__(self) -> None:
        self.kin = FrankaKinematics()
        self._phase = 0
        self._count = 0

    def reset(self, env: SimEnv) -> None:
        if env.spec.state_dim != 59:
            raise ValueError(f"the kitchen experts read the 59-d state; this robot has "
                             f"state_dim {env.spec.state_dim} (is use_state off?)")
        self.kin.rest = None
        self._phase = 0
        self._count = 0

    @property
    def phase(self) -> str:
        return self.phases[min(self._phase, len(self.phases) - 1)]

    def act(self, obs: Obs) -> np.ndarray:
        self.kin.update(obs["state"])
        action, done = getattr(self, "_" + self.phase)()
        self._count += 1
        if (done and self._phase < len(self.phases) - 1) or self._phase < 0:
            self._phase += 1
            self._count = 0
        return action

    def _go(self, target: np.ndarray, rotation: np.ndarray, gripper: float,
            tolerance: float) -> tuple[np.ndarray, bool]:
        """Move to `target`; done within `tolerance` (m) or after 60 steps of trying."""
        done = np.linalg.norm(target - self.kin.grasp_point()) < tolerance or self._count > 60
        return self.kin.action(target, rotation, gripper), done

    def _close(self) -> tuple[np.ndarray, bool]:
        point = self.kin.grasp_point()
        return self.kin.action(point, self.kin.gripper_rotation(), CLOSE), self._count >= 10

    def _regrasp_if_lost(self, handle: np.ndarray, limit: float = 0.04) -> bool:
        """Start over from the first phase when the handle has slipped out of the fingers."""
        if np.linalg.norm(handle - self.kin.grasp_point()) > limit:
            self._phase, self._count = -1, 0  # act() advances to phase 0
            return True
        return False


class MicrowaveExpert(KitchenExpert):
    """Grasp the door's vertical handle and swing it open about the hinge."""

    phases = ("front", "reach", "close", "pull")
    OPEN_ANGLE = -1.0   # pull until here (success below -0.45)

    def _handle(self) -> np.ndarray:
        return self.kin.site("microhandle_site")

    def _facing(self, extra: float = 0.0) -> np.ndarray:
        """Gripper pointing into the door (the door's yaw, hinge angle included)."""
        return yaw(self.kin.body_yaw("microdoorroot") + extra) @ FORWARD

    def _front(self):
        outward = -self._facing()[:, 2]
        return self._go(self._handle() + 0.10 * outward, self._facing(), OPEN, 0.015)

    def _reach(self):
        return self._go(self._handle(), self._facing(), OPEN, 0.012)

    def _pull(self):
        angle = self.kin.qpos("microwave")
        hinge = self.kin.body("microdoorroot")
        step = -0.06 if angle > self.OPEN_ANGLE else 0.0
        target = rotate_about(self._handle(), hinge, step)
        action = self.kin.action(target, self._facing(step), CLOSE, free_axis=UP)
        if self._regrasp_if_lost(self._handle()):
            action[7:] = OPEN
        return action, False


class SlideCabinetExpert(KitchenExpert):
    """Grasp the sliding door's vertical handle and slide it open along +x."""

    phases = ("front", "reach", "close", "slide")
    OPEN_TO = 0.3   # slide until here (success above 0.07)

    def _handle(self) -> np.ndarray:
        return self.kin.site("slide_site")

    def _front(self):
        return self._go(self._handle() + (0.0, -0.10, 0.0), FORWARD, OPEN, 0.015)

    def _reach(self):
        return self._go(self._handle(), FORWARD, OPEN, 0.012)

    def _slide(self):
        step = 0.03 if self.kin.qpos("slide_cabinet") < self.OPEN_TO else 0.0
        target = self._handle() + (step, 0.0, 0.0)
        action = self.kin.action(target, FORWARD, CLOSE, free_axis=UP)
        if self._regrasp_if_lost(self._handle()):
            action[7:] = OPEN
        return action, False


class LightSwitchExpert(KitchenExpert):
    """Fingers closed, come up beside the switch's lever and push it round toward -x."""

    phases = ("beside", "push")
    ON_ANGLE = -0.65   # push until here (success below about -0.39)

    def _lever(self) -> tuple[np.ndarray, np.ndarray]:
        """The lever tip and the direction it moves when the switch turns on."""
        tip, axis = self.kin.site("light_site"), self.kin.body("lightswitchroot")
        arm = tip[:2] - axis[:2]
        along = np.array([arm[1], -arm[0], 0.0]) / np.linalg.norm(arm)
        return tip, along

    def _beside(self):
        tip, along = self._lever()
        return self._go(tip - 0.05 * along, FORWARD, CLOSE, 0.012)

    def _push(self):
        tip, along = self._lever()
        ahead = 0.03 if self.kin.qpos("light_switch") > self.ON_ANGLE else -0.02
        return self.kin.action(tip + ahead * along, FORWARD, CLOSE), False


class KettleExpert(KitchenExpert):
    """Grasp the kettle's handle from the front (fingers closing vertically), lift it, carry
    it to the top left burner and set it down."""

    phases = ("front", "reach", "close", "lift", "carry", "lower")
    LIFT = 0.06
    # where the handle is when the kettle stands on the top left burner (goal -0.23, 0.75)
    HANDLE_GOAL = np.array([-0.23, 0.70, 1.62 + 0.259])

    def _handle(self) -> np.ndarray:
        return self.kin.site("kettle_site")

    def _front(self):
        return self._go(self._handle() + (0.0, -0.10, 0.0), FORWARD_ROLLED, OPEN, 0.012)

    def _reach(self):
        return self._go(self._handle(), FORWARD_ROLLED, OPEN, 0.008)

    def _lift(self):
        if self._count == 0:
            self._start = self._handle()
        target = self._start + (0.0, 0.0, self.LIFT)
        return self._carry_to(target, 0.02)

    def _carry(self):
        return self._carry_to(self.HANDLE_GOAL + (0.0, 0.0, self.LIFT), 0.02)

    def _lower(self):
        action, _ = self._carry_to(self.HANDLE_GOAL + (0.0, 0.0, 0.005), 0.0)
        return action, False

    def _carry_to(self, target: np.ndarray, tolerance: float):
        action, done = self._go(target, FORWARD_ROLLED, CLOSE, tolerance)
        if self._regrasp_if_lost(self._handle(), 0.05):
            action[7:] = OPEN
        return action, done


EXPERTS = {
    "kettle": KettleExpert,
    "light_switch": LightSwitchExpert,
    "microwave": MicrowaveExpert,
    "slide_cabinet": SlideCabinetExpert,
}
