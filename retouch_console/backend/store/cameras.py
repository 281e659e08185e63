"""Camera streams inside a recording (layout: ``docs/recording-format.md``, "Cameras").

Each camera ``<cam>`` is a group ``/cameras/<cam>`` with ``frames`` (M, H, W, 3) uint8 RGB and
``time`` (M,) float64 [s] on the recording's clock, strictly increasing; a camera runs at its own
rate (30 Hz by default), not the control rate. Frames are read one block at a time: a minute of
VGA video is 1.6 GB raw, more than an export should hold in memory.

The frame of an instant is the last one taken at or before it (:meth:`CameraStream.frame_at`),
never one from after it: before a stream's first frame there is none. A stream with fewer
frames than :data:`MIN_FRAME_SHARE` of its camera's rate asks for is sparse
(:func:`coverage`): the take and ``inspect`` say so.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.validate import fail

#: The group holding the camera streams.
CAMERAS_GROUP = "cameras"
#: A stream with fewer frames than this share of what its camera's rate asks for over the take
#: is sparse: the camera process could not keep up (a paced loop drops the frames it cannot draw
#: in time), and a policy trained on it sees the same image for many joint samples.
MIN_FRAME_SHARE = 0.5


def frame_share(frames: int, seconds: float, rate: float) -> float:
    """Frames taken over ``seconds`` [s] as a share of what ``rate`` [Hz] asks for (the take's
    first tick has a frame, so ``seconds · rate + 1`` is full); 1.0 when nothing was asked for."""
    wanted = math.floor(seconds * rate + 1e-9) + 1 if seconds > 0 and rate > 0 else 0
    return 1.0 if wanted <= 0 else frames / wanted


def sparse_warning(name: str, frames: int, seconds: float, rate: float, dropped: int = 0) -> str | None:
    """One line when ``frames`` over ``seconds`` [s] fall below :data:`MIN_FRAME_SHARE` of the
    camera's ``rate`` [Hz] (``dropped``: frames the take counted as not drawn in time); None
    when they do not."""
    share = frame_share(frames, seconds, rate)
    if share >= MIN_FRAME_SHARE:
        return None
    late = f", {dropped} dropped as too slow" if dropped else ""
    return (
        f"warning: camera '{name}' has {frames} frames in {seconds:.2f} s ({frames / seconds:.2g} Hz,"
        f" {share:.0%} of its {rate:g} Hz{late}): fewer than {MIN_FRAME_SHARE:.0%}, the frames are sparse"
    )


@dataclass(frozen=True)
class CameraStream:
    """One camera of a recording file: its name, frame time stamps [s], frame shape (H, W, 3),
    the camera's nominal rate [Hz] (None: not stored) and the frames its take dropped as too slow."""

    path: Path
    name: str
    time: np.ndarray
    shape: tuple[int, int, int]
    rate: float | None = None
    dropped: int = 0

    def frame_at(self, t: float) -> int | None:
        """The index of the frame in effect at ``t`` [s] on the recording's clock: the last
        taken at or before it; None before the first (no frame shows an instant before it)."""
        index = int(np.searchsorted(self.time, float(t), side="right")) - 1
        return index if index >= 0 else None

    def coverage(self, duration: float) -> str:
        """One line for ``inspect``: the frames, their mean rate over the recording's
        ``duration`` [s] against the camera's, and a warning when they are sparse."""
        rate = f" of {self.rate:g} Hz" if self.rate else ""
        late = f", {self.dropped} dropped" if self.dropped else ""
        mean = len(self.time) / max(duration, 1e-9)
        line = (
            f"camera      {self.name}: {len(self.time)} frames {self.shape[1]}×{self.shape[0]},"
            f" {self.time[0]:.3f} .. {self.time[-1]:.3f} s ({mean:.3g} Hz{rate}{late})"
        )
        warning = (
            None
            if not self.rate
            else sparse_warning(self.name, len(self.time), duration, self.rate, self.dropped)
        )
        return line if warning is None else f"{line}; {warning}"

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
            rate = cam.attrs.get("rate")
            rate = float(rate) if rate is not None and np.isfinite(rate) and rate > 0 else None
            dropped = int(cam.attrs.get("dropped", 0))
            out[name] = CameraStream(path, name, stamps, (int(shape[1]), int(shape[2]), 3), rate, dropped)
    return out


def camera_lines(path: Path, duration: float) -> list[str]:
    """``inspect``'s lines on the cameras of the recording file ``path`` (``duration`` [s]):
    one per stream (:meth:`CameraStream.coverage`), none without cameras."""
    return [stream.coverage(duration) for stream in camera_streams(path).values()]
