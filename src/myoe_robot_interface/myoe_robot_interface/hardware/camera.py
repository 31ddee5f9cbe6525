"""An OpenCV VideoCapture in a background thread that keeps the newest frame, resized to the
observation size and converted to upright RGB. Devices: an index ("0"), a device path
("/dev/video0") or anything else VideoCapture opens (a video file, for tests and replays)."""

from __future__ import annotations

import threading
import time

import cv2
import numpy as np


class CameraError(RuntimeError):
    """The camera cannot be opened or stopped delivering frames."""


def _source(device: str) -> int | str:
    return int(device) if device.strip().isdigit() else device


class Camera:
    """Grab frames continuously; `latest()` returns the newest one as HxWx3 uint8 RGB."""

    def __init__(self, device: str, height: int = 64, width: int = 64,
                 capture_width: int = 0, capture_height: int = 0, fps: float = 0.0,
                 loop: bool = False) -> None:
        if height <= 0 or width <= 0:
            raise ValueError(f"image size must be positive, got {height}x{width}")
        self.device, self.size, self.loop = device, (height, width), loop
        self.capture = cv2.VideoCapture(_source(device))
        if not self.capture.isOpened():
            raise CameraError(f"cannot open camera {device!r}: is it connected, and may this "
                              "user read it (group 'video')? `v4l2-ctl --list-devices` lists "
                              "cameras")
        for prop, value in ((cv2.CAP_PROP_FRAME_WIDTH, capture_width),
                            (cv2.CAP_PROP_FRAME_HEIGHT, capture_height),
                            (cv2.CAP_PROP_FPS, fps)):
            if value:
                self.capture.set(prop, value)
        self._lock = threading.Lock()
        self._frame: np.ndarray | None = None
        self._stamp = 0.0
        self.frames = 0
        self.error = ""
        self._stop = threading.Event()
        self._period = 1.0 / fps if fps > 0 else 0.0
        self._thread = threading.Thread(target=self._grab, name=f"camera {device}", daemon=True)
        self._thread.start()

    def _grab(self) -> None:
        while not self._stop.is_set():
            ok, frame = self.capture.read()
            if not ok and self.loop and self.frames:
                self.capture.set(cv2.CAP_PROP_POS_FRAMES, 0)
                ok, frame = self.capture.read()
            if not ok:
                self.error = f"camera {self.device!r} returned no frame"
                self._stop.wait(0.05)
                continue
            image = cv2.resize(frame, (self.size[1], self.size[0]), interpolation=cv2.INTER_AREA)
            with self._lock:
                self._frame = cv2.cvtColor(image, cv2.COLOR_BGR2RGB)
                self._stamp = time.monotonic()
                self.frames += 1
                self.error = ""
            if self._period:
                self._stop.wait(self._period)

    def age(self) -> float:
        """Seconds since the newest frame (inf before the first)."""
        with self._lock:
            return time.monotonic() - self._stamp if self._frame is not None else float("inf")

    def latest(self, timeout: float = 0.0) -> np.ndarray:
        """The newest frame; waits up to `timeout` s for the first one, then CameraError."""
        deadline = time.monotonic() + timeout
        while True:
            with self._lock:
                if self._frame is not None:
                    return self._frame.copy()
            if time.monotonic() >= deadline:
                raise CameraError(f"camera {self.device!r} has delivered no frame yet"
                                  + (f" ({self.error})" if self.error else ""))
            time.sleep(0.005)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=2.0)
        self.capture.release()
