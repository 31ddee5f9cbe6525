"""Cheap offscreen rendering of named MuJoCo cameras, upright.

Software (Mesa EGL) rendering is dominated by shadows, multisampling and reflections; switching
them off on the MjModel before the first render makes it 10-20x faster with frames that still
show the scene. A model camera whose up axis points down in the world (Meta-World's corner
cameras) renders rotated by 180 degrees; such a camera's frames are turned back upright here. A
"free" camera (a viewer pose: distance, azimuth, elevation, lookat) is always upright.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence

import mujoco
import numpy as np


@dataclasses.dataclass(frozen=True)
class FreeCamera:
    """A viewer camera not in the model: looks at `lookat` from a distance and angles (deg)."""

    lookat: tuple[float, float, float]
    distance: float
    azimuth: float
    elevation: float

    def to_mjv(self) -> mujoco.MjvCamera:
        camera = mujoco.MjvCamera()
        camera.type = mujoco.mjtCamera.mjCAMERA_FREE
        camera.lookat[:] = self.lookat
        camera.distance = self.distance
        camera.azimuth = self.azimuth
        camera.elevation = self.elevation
        return camera


def apply_cheap_settings(model: mujoco.MjModel, height: int, width: int) -> None:
    """No shadows, multisampling or reflections; an offscreen buffer of the image size."""
    model.vis.quality.shadowsize = 0
    model.vis.quality.offsamples = 0
    model.vis.global_.offwidth = max(int(width), 1)
    model.vis.global_.offheight = max(int(height), 1)
    model.light_castshadow[:] = 0
    model.mat_reflectance[:] = 0.0


def model_camera_names(model: mujoco.MjModel) -> list[str]:
    return [model.camera(i).name for i in range(model.ncam)]


def camera_is_upside_down(model: mujoco.MjModel, data: mujoco.MjData, name: str) -> bool:
    """True when the camera's image up axis (its y axis) points below the horizon."""
    camera_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
    up = data.cam_xmat[camera_id].reshape(3, 3)[:, 1]
    return bool(up[2] < 0.0)


def upright(image: np.ndarray, upside_down: bool) -> np.ndarray:
    """Turn a frame of an upside-down camera by 180 degrees (a rotation, never a mirror)."""
    return np.ascontiguousarray(image[::-1, ::-1]) if upside_down else image


class CameraRenderer:
    """Renders a fixed list of cameras of one MjModel to upright uint8 HxWx3 frames.

    `cameras` names model cameras; `free_cameras` adds viewer poses under names of their own.
    The upright correction of each model camera is decided once, from its pose at construction.
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, cameras: Sequence[str],
                 height: int, width: int,
                 free_cameras: Mapping[str, FreeCamera] | None = None) -> None:
        free_cameras = dict(free_cameras or {})
        known = model_camera_names(model) + sorted(free_cameras)
        unknown = [name for name in cameras if name not in known]
        if unknown:
            raise ValueError(f"unknown camera(s) {unknown}; this scene has {known}")
        if height <= 0 or width <= 0:
            raise ValueError(f"image size must be positive, got {height}x{width}")
        apply_cheap_settings(model, height, width)
        mujoco.mj_forward(model, data)
        self.model, self.data = model, data
        self.cameras = tuple(cameras)
        self._views: dict[str, mujoco.MjvCamera | str] = {}
        self.upside_down: dict[str, bool] = {}
        for name in self.cameras:
            if name in free_cameras:
                self._views[name] = free_cameras[name].to_mjv()
                self.upside_down[name] = False
            else:
                self._views[name] = name
                self.upside_down[name] = camera_is_upside_down(model, data, name)
        self._renderer = mujoco.Renderer(model, height, width)

    def render_raw(self, name: str) -> np.ndarray:
        """The frame as MuJoCo renders it, without the upright correction."""
        self._renderer.update_scene(self.data, camera=self._views[name])
        return self._renderer.render().copy()

    def render(self) -> dict[str, np.ndarray]:
        """One upright frame per camera, keyed by camera name."""
        return {name: upright(self.render_raw(name), self.upside_down[name])
                for name in self.cameras}

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
