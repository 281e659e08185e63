"""Camera frames of a take: written to a side file while it runs, then put into its recording.

While a take runs, :class:`CameraFileWriter` appends each camera's frames (one gzip chunk per
frame) and time stamps [s] to ``<path>.part``, from the camera process, never from the control
loop, holding a lock on ``<path>.lock`` (flock: HDF5 locks the data file itself) from before its
first instant; it is renamed to ``<path>`` when it is finished, so a reader knows a finished
file, one still being written and one whose writer died (:func:`camera_file_state`). When the
take is saved, :func:`attach_take_cameras` waits for the finished file and copies the streams
into the recording as ``/cameras/<cam>`` (layout: ``docs/recording-format.md``, "Cameras") on a
copy of the file that then replaces it atomically, like a label: the file is at every moment
either without cameras or complete. A segment edit's frames are mapped onto the parent's clock
and spliced between the parent's own frames (:func:`attach_cameras` with ``source_time``).

The file is written in HDF5's single-writer mode (SWMR) and flushed after every frame, so a
writer killed mid-take (kill -9, a crash) leaves a ``.part`` whose every frame up to the last
flush reads back: a recovered take and a take whose camera process died get those frames
(:func:`attach_cameras` with ``intact``, which also stops at the first frame a truncated file
does not hold whole). Measured: the flush costs nothing beside the frame's compression.
"""

from __future__ import annotations

import fcntl
import os
import shutil
import time as _time
import zlib
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.cameras import CAMERAS_GROUP
from retouch_console.backend.store.paths import CAMERA_SUFFIX
from retouch_console.errors import RecordingError

#: gzip level 1: fast enough for 30 Hz VGA on one core, every HDF5 tool reads it.
FRAME_COMPRESSION = {"compression": "gzip", "compression_opts": 1, "shuffle": False}
#: The suffix of a camera file still being written.
PARTIAL = ".part"
#: How long [s] a saved take waits for a camera file nobody has started yet (the camera process
#: may still be starting on a loaded machine); one being written is waited for as long as it takes.
CAMERA_FILE_WAIT = 120.0


#: What a camera file is, by the state of its files (:func:`camera_file_state`).
FINISHED, WRITING, CUT, ABSENT = "finished", "writing", "cut", "absent"
#: The suffix a camera file that could not be read is kept under (never deleted).
BROKEN = ".broken"
# The files of one camera file: itself, while written, its lock, the lock before its name.
_PARTS = ("", PARTIAL, ".lock", ".lock.new")


def partial_path(path: Path) -> Path:
    return path.with_name(path.name + PARTIAL)


def lock_path(path: Path) -> Path:
    return path.with_name(path.name + ".lock")


def camera_file_of(name: str) -> str | None:
    """The camera file (its name, ``….cameras.h5``) that the file ``name`` is part of (the file
    itself, its ``.part``, its lock), or None for any other file (a ``.broken`` one too)."""
    for part in _PARTS:
        if name.endswith(CAMERA_SUFFIX + part) and len(name) > len(CAMERA_SUFFIX + part):
            return name[: len(name) - len(part)] if part else name
    return None


def camera_file_state(path: Path) -> str:
    """The camera file ``path`` is FINISHED (renamed to ``path``), WRITING (its writer holds the
    lock), CUT (its writer let go without finishing it: it died; ``<path>.part`` is what it wrote)
    or ABSENT (not begun, or gone)."""
    if path.exists():
        return FINISHED
    try:
        fd = os.open(lock_path(path), os.O_RDONLY)
    except FileNotFoundError:  # not begun yet, or finished just now (the look below sees it)
        pass
    else:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            return WRITING
        finally:
            os.close(fd)
    if path.exists():
        return FINISHED
    return CUT if partial_path(path).exists() else ABSENT


def remove_camera_file(path: Path) -> None:
    """Delete every file of the camera file ``path`` (its writer has finished or died)."""
    for part in _PARTS:
        path.with_name(path.name + part).unlink(missing_ok=True)


def keep_broken(path: Path) -> Path:
    """Keep what the camera file ``path`` holds under ``….broken`` (it could not be read; like a
    broken journal it is never deleted) and remove its other files; returns the new name."""
    source = path if path.exists() else partial_path(path)
    kept = source.with_name(source.name + BROKEN)
    try:
        os.replace(source, kept)
    except FileNotFoundError:
        pass
    remove_camera_file(path)
    return kept


def open_camera_file(path: Path) -> h5py.File:
    """A camera file to read: a finished one, or the ``.part`` of a writer that died (open for
    SWMR writing in its header, so only a SWMR reader may open it; it reads as of its last flush)."""
    try:
        return h5py.File(path, "r")
    except OSError:
        return h5py.File(path, "r", swmr=True)


def intact_frames(cam: h5py.Group) -> int:
    """How many leading frames of the camera group ``cam`` are whole: each with a finite time
    stamp [s] later than the one before and a chunk that inflates to exactly one frame (a cut or
    truncated file may hold less than its shapes say). Reads (and inflates) every chunk."""
    try:
        frames = cam["frames"]
        times = np.asarray(cam["time"][()], dtype=np.float64)
        size = int(np.prod(frames.shape[1:]))
        count = min(int(frames.shape[0]), int(times.shape[0]))
    except (OSError, KeyError, ValueError, TypeError, RuntimeError):
        return 0
    good = np.isfinite(times[:count])
    good[1:] &= np.diff(times[:count]) > 0
    count = int(np.argmin(good)) if not good.all() else count
    for row in range(count):
        try:
            mask, chunk = frames.id.read_direct_chunk((row, 0, 0, 0))
            whole = mask == 0 and len(zlib.decompress(chunk)) == size
        except (OSError, KeyError, ValueError, RuntimeError, zlib.error):
            whole = False
        if not whole:
            return row
    return count


class CameraFileWriter:
    """Appends frames of named cameras, (H, W, 3) uint8 each, to a new HDF5 file for ``path``.

    rate: the cameras' nominal frame rate [Hz] (stored as an attribute); ``dropped`` per camera is
    stored on close: frames the camera could not take in time (the loop never waits for it).
    """

    def __init__(self, path: Path, names: tuple[str, ...], shape: tuple[int, int, int], rate: float) -> None:
        self.path = Path(path)
        self.names = names
        self.shape = shape
        self.count = 0
        part = partial_path(self.path)
        lock = lock_path(self.path)
        tmp = lock.with_name(lock.name + ".new")
        self._lock = None
        try:
            # Locked before it has its name: a reader never sees it unlocked while it is written.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.rename(tmp, lock)
            self._lock = fd
            self.file = h5py.File(part, "w", libver="latest")  # SWMR needs the newest format
        except OSError as exc:
            self._release()
            raise RecordingError(f"{self.path}: cannot create the camera file ({exc})") from None
        group = self.file.create_group(CAMERAS_GROUP)
        self.frames, self.times = {}, {}
        for name in names:
            cam = group.create_group(name)
            cam.attrs["rate"] = float(rate)
            cam.attrs["dropped"] = 0  # set on close; SWMR may change an attribute, not add one
            self.frames[name] = cam.create_dataset(
                "frames",
                (0, *shape),
                np.uint8,
                maxshape=(None, *shape),
                chunks=(1, *shape),
                **FRAME_COMPRESSION,
            )
            self.times[name] = cam.create_dataset("time", (0,), np.float64, maxshape=(None,), chunks=(256,))
        # From here on the file on disk is whole after every flush, whenever its writer dies.
        self.file.swmr_mode = True

    def append(self, time: float, images: dict[str, np.ndarray]) -> None:
        """One frame of every camera, taken at ``time`` [s] on the recording's clock; on disk
        (as far as a kill of this process goes: no fsync) when it returns."""
        row = self.count
        for name in self.names:
            frames, times = self.frames[name], self.times[name]
            frames.resize(row + 1, axis=0)
            frames[row] = images[name]
            times.resize(row + 1, axis=0)
            times[row] = time
        self.file.flush()
        self.count += 1

    def close(self, dropped: int = 0, keep: bool = True) -> None:
        """Finish the file (``dropped``: frames not taken in time, the same for every camera) and
        give it its name; ``keep`` False deletes it instead (a discarded take)."""
        if self._lock is None:
            return
        part = partial_path(self.path)
        try:
            if self.file.id.valid:
                for name in self.names:
                    self.file[f"{CAMERAS_GROUP}/{name}"].attrs["dropped"] = int(dropped)
                self.file.close()
            if keep:
                fsync_path(part)
                os.replace(part, self.path)
            else:
                part.unlink(missing_ok=True)
        finally:
            self._release()

    def _release(self) -> None:
        if self._lock is not None:
            lock_path(self.path).unlink(missing_ok=True)
            os.close(self._lock)
            self._lock = None


def settle_camera_file(path: Path, timeout: float = CAMERA_FILE_WAIT) -> str:
    """Wait until the camera file ``path`` is no longer being written: FINISHED, CUT (its writer
    died) or, once ``timeout`` [s] passed without one begun, ABSENT. One being written is waited
    for as long as it takes."""
    deadline = _time.monotonic() + timeout
    while True:
        state = camera_file_state(path)
        if state in (FINISHED, CUT) or (state == ABSENT and _time.monotonic() >= deadline):
            return state
        _time.sleep(0.02)


def wait_for_camera_file(path: Path, timeout: float = CAMERA_FILE_WAIT) -> str | None:
    """Wait until the camera file ``path`` is finished; None, or why it will not be."""
    state = settle_camera_file(path, timeout)
    if state == FINISHED:
        return None
    if state == CUT:
        return "the camera process ended before it finished the take's frames"
    return f"no camera file within {timeout:g} s (the camera process did not start?)"


def attach_cameras(
    recording: Path,
    camera_file: Path,
    *,
    first_time: float | None = None,
    parent: Path | None = None,
    source_time: tuple[np.ndarray, np.ndarray] | None = None,
    span: tuple[float, float] | None = None,
    intact: bool = False,
) -> int:
    """Copy the camera streams of ``camera_file`` into the recording file ``recording``
    (atomically replaced); frames before ``first_time`` [s] (the take's first tick) and after the
    recording's end are left out, so every frame lies within the recording. Returns the frames
    copied per camera.

    A segment edit's child: ``source_time`` = (take time, parent time) [s] of the take's rows maps
    the frames onto the parent's clock; only those inside ``span`` [s] (the spliced stretch) are
    kept, and ``parent``'s own frames of the same camera fill the rest.

    ``intact``: the file was cut mid-write (its writer died): only each camera's
    :func:`intact_frames` are copied, and a camera that cannot be read is left out.
    """
    tmp = temporary_path(recording.parent, recording.stem)
    copied = 0
    try:
        shutil.copyfile(recording, tmp)
        with open_camera_file(camera_file) as src, h5py.File(tmp, "r+") as dst:
            if CAMERAS_GROUP in dst:
                raise RecordingError(f"{recording}: already has cameras")
            start, end = float(dst["time"][0]), float(dst["time"][-1])
            parent_file = h5py.File(parent, "r") if parent is not None else None
            try:
                for name, cam in src[CAMERAS_GROUP].items():
                    count = intact_frames(cam) if intact else None
                    if count == 0:
                        continue
                    times = cam["time"][()] if count is None else cam["time"][:count]
                    if source_time is not None:
                        times = np.interp(times, source_time[0], source_time[1])
                    low = start if first_time is None else max(first_time, start)
                    keep = (times >= low - 1e-9) & (times <= end + 1e-9)
                    if span is not None:
                        keep &= (times >= span[0]) & (times <= span[1])
                    pieces = [(cam, np.flatnonzero(keep), times)]
                    other = None if parent_file is None else parent_file.get(f"{CAMERAS_GROUP}/{name}")
                    if other is not None and span is not None:
                        own = other["time"][()]
                        outside = np.flatnonzero((own < span[0]) | (own > span[1]))
                        pieces.append((other, outside, own))
                    count = _write_stream(dst, name, cam, pieces)
                    copied = max(copied, count)
            finally:
                if parent_file is not None:
                    parent_file.close()
        fsync_path(tmp)
        os.replace(tmp, recording)
        fsync_path(recording.parent)
    except OSError as exc:
        raise RecordingError(f"{recording}: cannot add the cameras ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return copied


def _write_stream(dst: h5py.File, name: str, cam: h5py.Group, pieces) -> int:
    """``/cameras/<name>`` of ``dst`` from (group, rows, times) pieces, in time order; the
    compressed chunks are copied as they are. Returns the frames written (none: no group)."""
    rows = [(float(times[r]), group, int(r)) for group, index, times in pieces for r in index]
    rows.sort(key=lambda row: row[0])
    kept, last = [], -np.inf
    for row in rows:  # strictly increasing time stamps
        if row[0] > last:
            kept.append(row)
            last = row[0]
    if not kept:
        return 0
    out = dst.create_group(f"{CAMERAS_GROUP}/{name}")
    for key, value in cam.attrs.items():
        out.attrs[key] = value
    shape = cam["frames"].shape[1:]
    ds = out.create_dataset("frames", (len(kept), *shape), np.uint8, chunks=(1, *shape), **FRAME_COMPRESSION)
    for k, (_, group, source_row) in enumerate(kept):
        frames = group["frames"]
        if frames.shape[1:] != shape:
            raise RecordingError(f"camera '{name}': the parent's frames are {frames.shape[1:]}, not {shape}")
        mask, chunk = frames.id.read_direct_chunk((source_row, 0, 0, 0))
        ds.id.write_direct_chunk((k, 0, 0, 0), chunk, mask)
    out["time"] = np.array([row[0] for row in kept])
    return len(kept)


def attach_take_cameras(
    recording: Path, camera_file: Path, timeout: float = CAMERA_FILE_WAIT, **mapping
) -> str:
    """Wait for a take's camera file, put its frames into the saved ``recording`` and remove it.

    Never raises: the take is saved already; returns one line saying what happened (the frames
    kept, or why none). See :func:`put_take_cameras`.
    """
    return put_take_cameras(recording, camera_file, timeout, **mapping)[1]


def put_take_cameras(
    recording: Path, camera_file: Path, timeout: float = CAMERA_FILE_WAIT, **mapping
) -> tuple[int, str]:
    """:func:`attach_take_cameras`, also returning the frames kept per camera (0: none).

    A file whose writer died (CUT: the camera process, or the whole take, was killed) gives the
    frames it holds whole. The camera file is removed once its frames are in the recording or it
    held none; one that cannot be read at all is kept as ``….broken``. Waits ``timeout`` [s] for
    a file not begun (0 in a recovery: the take is dead, whatever was begun is there).
    """
    state = settle_camera_file(camera_file, timeout)
    if state == ABSENT:
        remove_camera_file(camera_file)  # a stale lock, at most
        if timeout <= 0:
            return 0, f"saved without cameras: its camera file {camera_file.name} is missing"
        why = f"no camera file within {timeout:g} s (the camera process did not start?)"
        return 0, f"saved without cameras: {why}"
    cut = state == CUT
    source = partial_path(camera_file) if cut else camera_file
    try:
        with open_camera_file(source) as f:
            group = f[CAMERAS_GROUP]
            names = list(group)
            dropped = max((int(group[n].attrs.get("dropped", 0)) for n in names), default=0)
            claimed = max((int(group[n]["time"].shape[0]) for n in names), default=0)
    except (OSError, KeyError, ValueError, RuntimeError) as exc:
        kept = keep_broken(camera_file)
        reason = " ".join(str(exc).split())[:160]
        return 0, f"saved without cameras: {source.name} cannot be read ({reason}); kept as {kept.name}"
    try:
        copied = attach_cameras(recording, source, first_time=0.0, intact=cut, **mapping)
    except (OSError, KeyError, RecordingError) as exc:
        remove_camera_file(camera_file)
        return 0, f"saved without cameras: {exc}"
    if copied == 0 and cut and claimed:
        kept = keep_broken(camera_file)
        return 0, f"saved without cameras: {source.name} holds no readable frame; kept as {kept.name}"
    remove_camera_file(camera_file)
    if copied == 0:
        return 0, "saved without cameras: no frame was taken"
    late = f", {dropped} dropped (too slow)" if dropped else ""
    if cut:
        late += " (the camera file was cut: the frames it held whole)"
    return copied, f"cameras: {copied} frames of {', '.join(names)}{late}"
