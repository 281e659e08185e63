"""The cameras of a robot's simulation: ``[cameras]`` of ``robot.toml``.

A camera is fixed in the world or to the follower's hand link, looks from ``position`` [m]
towards ``look_at`` [m] (both in its mount's frame) with ``up`` up in the image, and has a
vertical field of view ``fovy_deg`` [deg]. Every camera shares one rate [Hz] and image size [px].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from retouch_console.errors import ConfigError

#: Where a camera may be fixed.
MOUNTS = ("world", "hand")


@dataclass(frozen=True)
class CameraSpec:
    """One camera: name, mount ("world" or "hand"), position and look-at point [m] in the
    mount's frame, up direction, vertical field of view [deg]."""

    name: str
    mount: str
    position: tuple[float, float, float]
    look_at: tuple[float, float, float]
    up: tuple[float, float, float]
    fovy_deg: float

    def xyaxes(self) -> np.ndarray:
        """MuJoCo's camera frame as (x axis, y axis), 6 numbers: the camera looks along −z."""
        forward = np.subtract(self.look_at, self.position)
        forward /= np.linalg.norm(forward)
        right = np.cross(forward, self.up)
        right /= np.linalg.norm(right)
        return np.concatenate([right, np.cross(right, forward)])


@dataclass(frozen=True)
class CameraSetup:
    """Every camera of the robot, their frame rate [Hz] and image size [px]."""

    cameras: tuple[CameraSpec, ...]
    rate: float
    width: int
    height: int

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(c.name for c in self.cameras)

    def choose(self, names: list[str] | None) -> CameraSetup:
        """The cameras named (None: all), in the order given; an unknown name is one line."""
        if names is None:
            return self
        by_name = {c.name: c for c in self.cameras}
        unknown = [n for n in names if n not in by_name]
        if unknown:
            raise ConfigError(f"no camera {', '.join(unknown)}; the cameras are {', '.join(self.names)}")
        return CameraSetup(tuple(by_name[n] for n in names), self.rate, self.width, self.height)


#: A robot without a [cameras] table has no cameras (the numbers are unused then).
NO_CAMERAS = CameraSetup((), 30.0, 320, 240)


class _Table(Protocol):
    """The loader's typed look-ups in one table (``config._Reader``; the loader imports this
    module, so this one names only what it uses)."""

    path: Any

    def get(self, key: str, kind: Any, default: Any = ...) -> Any: ...

    def vector(self, key: str, length: int, default: Any = ...) -> tuple[float, ...]: ...

    def fail(self, problem: str) -> None: ...


class _HasCameras(Protocol):
    cameras: CameraSetup


def read_cameras(table: _Table | None) -> CameraSetup:
    """``[cameras]`` of ``robot.toml`` (``table`` None: no such table, no cameras); called by the
    robot's loader, every error one line naming the file and the key."""
    if table is None:
        return NO_CAMERAS
    path = table.path
    rate = table.get("rate", float)
    width, height = table.get("width", int), table.get("height", int)
    if not (rate > 0 and 8 <= width <= 4096 and 8 <= height <= 4096):
        table.fail("[cameras] needs rate > 0 Hz and width and height of 8 … 4096 px")
    cameras = []
    for i, entry in enumerate(table.get("camera", list, [])):
        cam = type(table)(path, entry, f"cameras.camera[{i}]")  # the loader's _Reader
        spec = CameraSpec(
            name=cam.get("name", str),
            mount=cam.get("mount", str),
            position=cam.vector("position", 3),
            look_at=cam.vector("look_at", 3),
            up=cam.vector("up", 3),
            fovy_deg=cam.get("fovy_deg", float),
        )
        if spec.mount not in MOUNTS:
            cam.fail(f"[cameras.camera] '{spec.name}': mount must be {' or '.join(MOUNTS)}")
        forward = np.subtract(spec.look_at, spec.position)
        if np.linalg.norm(forward) < 1e-6 or np.linalg.norm(np.cross(forward, spec.up)) < 1e-6:
            cam.fail(f"[cameras.camera] '{spec.name}': look_at must differ from position, not along up")
        if not 1 <= spec.fovy_deg <= 170 or not math.isfinite(spec.fovy_deg):
            cam.fail(f"[cameras.camera] '{spec.name}': fovy_deg must be within 1 … 170")
        cameras.append(spec)
    names = [c.name for c in cameras]
    if len(set(names)) != len(names) or not all(n.isidentifier() for n in names):
        table.fail("[cameras.camera] names must be distinct identifiers")
    return CameraSetup(tuple(cameras), rate, width, height)


def load_cameras(config: _HasCameras) -> CameraSetup:
    """The robot's cameras, as its loader read them (``config.cameras``)."""
    return config.cameras
