"""USB cameras of a real rig, through OpenCV (the optional extra ``retouch-console[cameras]``).

:class:`CaptureSource` opens each device (an index such as ``0``, or a path: ``/dev/video2``,
or a video file, which then plays as a camera) and gives, for every frame asked of it, the next
frame each device delivers, resized to the configured size and converted to RGB, (H, W, 3)
uint8: the same :class:`~retouch_console.backend.runtime.cameras.Source` the simulation's
renderer is. A device that stops delivering (unplugged, the end of a video file) is an error
that names it; the take it happens in keeps the frames taken so far.
"""

from __future__ import annotations

import numpy as np

from retouch_console.errors import ConfigError

#: What to install when OpenCV is missing.
EXTRA = "pip install 'retouch-console[cameras]'"


def require_cv2():
    """The ``cv2`` module, or a one-line ConfigError naming the extra that brings it."""
    try:
        import cv2
    except ImportError:
        raise ConfigError(f"--camera needs OpenCV: {EXTRA}") from None
    return cv2


def parse_device(device: str) -> int | str:
    """A device as OpenCV opens it: an index (``"0"`` → 0) or a path."""
    text = device.strip()
    if not text:
        raise ConfigError("--camera NAME=DEVICE: the device is empty (an index such as 0, or a path)")
    return int(text) if text.isdigit() else text


def open_device(name: str, device: str):
    """An opened ``cv2.VideoCapture`` of ``device`` that has given one frame (else a one-line error)."""
    cv2 = require_cv2()
    capture = cv2.VideoCapture(parse_device(device))
    if not capture.isOpened():
        capture.release()
        raise ConfigError(f"camera '{name}': cannot open device {device}")
    capture.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, not an old one from a queue
    return capture


def check_device(name: str, device: str) -> None:
    """Open ``device``, read one frame, release it: a bad device is one line before any work."""
    capture = open_device(name, device)
    try:
        ok, _ = capture.read()
    finally:
        capture.release()
    if not ok:
        raise ConfigError(f"camera '{name}': device {device} gives no frames")


def to_rgb(frame: np.ndarray, height: int, width: int) -> np.ndarray:
    """OpenCV's frame (BGR, grey or BGRA) as (height, width, 3) uint8 RGB."""
    cv2 = require_cv2()
    if frame.dtype != np.uint8:
        frame = cv2.convertScaleAbs(frame, alpha=255.0 / max(float(frame.max()), 1.0))
    if frame.ndim == 2:
        frame = cv2.cvtColor(frame, cv2.COLOR_GRAY2RGB)
    elif frame.shape[2] == 4:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGRA2RGB)
    else:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2RGB)
    if frame.shape[:2] != (height, width):
        shrink = frame.shape[0] > height or frame.shape[1] > width
        how = cv2.INTER_AREA if shrink else cv2.INTER_LINEAR
        frame = cv2.resize(frame, (width, height), interpolation=how)
    return np.ascontiguousarray(frame, dtype=np.uint8)


class CaptureSource:
    """USB cameras ``devices`` ((name, device) pairs), each image ``height`` × ``width`` px RGB.

    ``render(qpos)`` ignores the pose (the world is real) and reads the next frame of every device.
    """

    def __init__(self, devices: tuple[tuple[str, str], ...], height: int, width: int) -> None:
        self.names = tuple(n for n, _ in devices)
        self.devices = dict(devices)
        self.height, self.width = height, width
        self.captures = {}
        try:
            for name, device in devices:
                self.captures[name] = open_device(name, device)
        except BaseException:
            self.close()
            raise

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        out = {}
        for name, capture in self.captures.items():
            ok, frame = capture.read()
            if not ok or frame is None:
                device = self.devices[name]
                raise ConfigError(
                    f"camera '{name}': device {device} gave no frame (unplugged, or the video ended)"
                )
            out[name] = to_rgb(frame, self.height, self.width)
        return out

    def close(self) -> None:
        for capture in self.captures.values():
            capture.release()
        self.captures = {}
