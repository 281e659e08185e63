"""Camera frames of a take: written to a side file while it runs, then put into its recording.

While a take runs, :class:`CameraFileWriter` appends each camera's frames (one gzip chunk per
frame) and time stamps [s] to ``<journal>.cameras.h5`` beside the take's journal, from the
camera thread, never from the control loop. When the take is saved, :func:`attach_cameras`
copies the streams into the recording as ``/cameras/<cam>`` (layout:
``docs/recording-format.md``, "Cameras") on a copy of the file that then replaces it
atomically, like a label: the file is at every moment either without cameras or complete.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.cameras import CAMERAS_GROUP
from retouch_console.errors import RecordingError

#: gzip level 1: fast enough for 30 Hz VGA on one core, every HDF5 tool reads it.
FRAME_COMPRESSION = {"compression": "gzip", "compression_opts": 1, "shuffle": False}


class CameraFileWriter:
    """Appends frames of named cameras, (H, W, 3) uint8 each, to a new HDF5 file at ``path``.

    rate: the cameras' nominal frame rate [Hz] (stored as an attribute); ``dropped`` per camera is
    stored on close: frames the camera could not take in time (the loop never waits for it).
    """

    def __init__(self, path: Path, names: tuple[str, ...], shape: tuple[int, int, int], rate: float) -> None:
        self.path = Path(path)
        self.names = names
        self.shape = shape
        self.count = 0
        try:
            self.file = h5py.File(self.path, "w-")
        except (OSError, FileExistsError) as exc:
            raise RecordingError(f"{self.path}: cannot create the camera file ({exc})") from None
        group = self.file.create_group(CAMERAS_GROUP)
        self.frames, self.times = {}, {}
        for name in names:
            cam = group.create_group(name)
            cam.attrs["rate"] = float(rate)
            self.frames[name] = cam.create_dataset(
                "frames",
                (0, *shape),
                np.uint8,
                maxshape=(None, *shape),
                chunks=(1, *shape),
                **FRAME_COMPRESSION,
            )
            self.times[name] = cam.create_dataset("time", (0,), np.float64, maxshape=(None,), chunks=(256,))

    def append(self, time: float, images: dict[str, np.ndarray]) -> None:
        """One frame of every camera, taken at ``time`` [s] on the recording's clock."""
        row = self.count
        for name in self.names:
            frames, times = self.frames[name], self.times[name]
            frames.resize(row + 1, axis=0)
            frames[row] = images[name]
            times.resize(row + 1, axis=0)
            times[row] = time
        self.count += 1

    def close(self, dropped: int = 0) -> None:
        """Finish the file; ``dropped``: frames not taken in time (the same for every camera)."""
        if self.file.id.valid:
            for name in self.names:
                self.file[f"{CAMERAS_GROUP}/{name}"].attrs["dropped"] = int(dropped)
            self.file.close()


def attach_cameras(recording: Path, camera_file: Path, *, first_time: float | None = None) -> int:
    """Copy the camera streams of ``camera_file`` into the recording file ``recording``
    (atomically replaced); frames before ``first_time`` [s] (the take's first tick) are left out,
    so every frame lies within the recording. Returns the frames copied per camera."""
    tmp = temporary_path(recording.parent, recording.stem)
    copied = 0
    try:
        shutil.copyfile(recording, tmp)
        with h5py.File(camera_file, "r") as src, h5py.File(tmp, "r+") as dst:
            if CAMERAS_GROUP in dst:
                raise RecordingError(f"{recording}: already has cameras")
            end = float(dst["time"][-1])
            for name, cam in src[CAMERAS_GROUP].items():
                times = cam["time"][()]
                keep = (times <= end) if first_time is None else (times >= first_time) & (times <= end)
                index = np.flatnonzero(keep)
                if index.size == 0:
                    continue
                frames = cam["frames"]
                out = dst.create_group(f"{CAMERAS_GROUP}/{name}")
                for key, value in cam.attrs.items():
                    out.attrs[key] = value
                shape = frames.shape[1:]
                ds = out.create_dataset(
                    "frames", (index.size, *shape), np.uint8, chunks=(1, *shape), **FRAME_COMPRESSION
                )
                for row, source_row in enumerate(index):  # compressed chunks as they are
                    mask, chunk = frames.id.read_direct_chunk((int(source_row), 0, 0, 0))
                    ds.id.write_direct_chunk((row, 0, 0, 0), chunk, mask)
                out["time"] = times[index]
                copied = int(index.size)
        fsync_path(tmp)
        os.replace(tmp, recording)
        fsync_path(recording.parent)
    except OSError as exc:
        raise RecordingError(f"{recording}: cannot add the cameras ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return copied
