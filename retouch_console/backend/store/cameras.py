"""Camera streams inside a recording (layout: ``docs/recording-format.md``, "Cameras").

Each camera ``<cam>`` is a group ``/cameras/<cam>`` with ``frames`` (M, H, W, 3) uint8 RGB and
``time`` (M,) float64 [s] on the recording's clock, strictly increasing; a camera runs at its own
rate (30 Hz by default), not the control rate. Frames are read one block at a time: a minute of
VGA video is 1.6 GB raw, more than an export should hold in memory.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.validate import fail

#: The group holding the camera streams.
CAMERAS_GROUP = "cameras"


@dataclass(frozen=True)
class CameraStream:
    """One camera of a recording file: its name, frame time stamps [s] and frame shape (H, W, 3)."""

    path: Path
    name: str
    time: np.ndarray
    shape: tuple[int, int, int]

    def frames(self, index: np.ndarray, block: int = 64) -> Iterator[np.ndarray]:
        """The frames at ``index`` (non-decreasing, repeats allowed), in blocks of ``block`` frames
        (B, H, W, 3) uint8."""
        index = np.asarray(index, dtype=np.int64)
        with h5py.File(self.path, "r") as f:
            ds = f[f"{CAMERAS_GROUP}/{self.name}/frames"]
            for start in range(0, index.shape[0], block):
                picks = index[start : start + block]
                wanted, back = np.unique(picks, return_inverse=True)  # h5py reads increasing indices
                yield np.asarray(ds[wanted], dtype=np.uint8)[back]


def camera_streams(path: Path) -> dict[str, CameraStream]:
    """Every camera stream of a recording file, by name (empty when it has none), checked for shape,
    dtype and increasing time stamps."""
    where = str(path)
    out: dict[str, CameraStream] = {}
    with h5py.File(path, "r") as f:
        group = f.get(CAMERAS_GROUP)
        if group is None:
            return out
        if not isinstance(group, h5py.Group):
            raise fail(where, f"'/{CAMERAS_GROUP}' must be a group")
        for name in sorted(group):
            cam = group[name]
            frames, time = cam.get("frames"), cam.get("time")
            if not isinstance(frames, h5py.Dataset) or not isinstance(time, h5py.Dataset):
                raise fail(where, f"camera '{name}' needs datasets 'frames' and 'time'")
            shape = frames.shape
            if len(shape) != 4 or shape[3] != 3 or frames.dtype != np.uint8:
                found = f"{shape} {frames.dtype}"
                raise fail(where, f"camera '{name}': frames {found}, expected (M, H, W, 3) uint8")
            stamps = np.asarray(time[()], dtype=np.float64)
            if stamps.shape != (shape[0],) or shape[0] == 0:
                raise fail(where, f"camera '{name}': {stamps.shape[0]} time stamps for {shape[0]} frames")
            if not np.isfinite(stamps).all() or (np.diff(stamps) <= 0).any():
                raise fail(where, f"camera '{name}': time stamps must be finite and strictly increasing")
            out[name] = CameraStream(path, name, stamps, (int(shape[1]), int(shape[2]), 3))
    return out
