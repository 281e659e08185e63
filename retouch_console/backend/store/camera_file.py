"""Camera frames of a take: written to a side file while it runs, then put into its recording.

While a take runs, :class:`CameraFileWriter` appends each camera's frames (one zlib chunk per
frame, as HDF5's gzip filter makes them) and time stamps [s] to ``<path>.part``, from the camera
process, never from the control loop, holding a lock on ``<path>.lock`` (flock) from before its
first instant. ``.part`` is a log (layout below) that is only appended to, so a writer killed
mid-take (kill -9, a crash) leaves every frame it wrote before, readable up to the first record
that is short or fails its checksum (HDF5 written by a process killed mid-take did not open at
all, and a truncated file of HDF5's single-writer mode hung its reader for more than 20 s).
When the take ends the log becomes an HDF5 file ``<path>`` (the compressed chunks copied as they
are) and the log goes, so a reader knows a finished file, one still being written and one whose
writer died (:func:`camera_file_state`). When the take is saved, :func:`attach_take_cameras`
waits for the finished file and copies the streams into the recording as ``/cameras/<cam>``
(layout: ``docs/recording-format.md``, "Cameras") on a copy of the file that then replaces it
atomically, like a label: the file is at every moment either without cameras or complete. A
segment edit's frames are mapped onto the parent's clock and spliced between the parent's own
frames (:func:`attach_cameras` with ``source_time``). The log of a writer that died is finished
the same way by whoever attaches it (:func:`finish_cut_camera_file`): a recovered take, or a
take whose camera process died, gets the frames it holds.

``.part`` (little-endian)::

    header  b"RTCAM001" | uint32 n | n bytes of UTF-8 JSON (cameras, shape, rate) | uint32 crc32
    frame*  b"RTF1" | uint32 camera | uint32 row | float64 time | uint32 n | uint32 crc32 | n bytes

``camera`` indexes the header's cameras, ``row`` counts that camera's frames from 0, ``time``
[s] increases per camera; the n bytes are the frame (H, W, 3) uint8 deflated (zlib, level 1).
"""

from __future__ import annotations

import fcntl
import json
import logging
import math
import os
import shutil
import struct
import time as _time
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.cameras import CAMERAS_GROUP, sparse_warning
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
# The files of one camera file: itself, its log, its lock, the lock and the HDF5 file before
# they have their names.
_PARTS = ("", PARTIAL, ".lock", ".lock.new", ".new")
_LOG_MAGIC = b"RTCAM001"
_FRAME_MAGIC = b"RTF1"
_FRAME = struct.Struct("<4sIIdII")
_U32 = struct.Struct("<I")
log = logging.getLogger(__name__)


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


@dataclass
class FrameLog:
    """What a camera log holds: the cameras' names, frame shape (H, W, 3) and rate [Hz], and per
    camera its frames' time stamps [s] and where their chunks lie in the log (offset, bytes);
    ``torn``: bytes after the last whole record (a cut or damaged tail, left out)."""

    names: tuple[str, ...]
    shape: tuple[int, int, int]
    rate: float
    times: list[list[float]] = field(default_factory=list)
    chunks: list[list[tuple[int, int]]] = field(default_factory=list)
    torn: bool = False

    def __post_init__(self) -> None:
        if not self.times:
            self.times = [[] for _ in self.names]
            self.chunks = [[] for _ in self.names]

    @property
    def frames(self) -> int:
        """Frames per camera (the most of any camera)."""
        return max((len(t) for t in self.times), default=0)


def _log_header(names: tuple[str, ...], shape: tuple[int, int, int], rate: float) -> bytes:
    body = json.dumps({"cameras": list(names), "shape": list(shape), "rate": float(rate)}).encode()
    return _LOG_MAGIC + _U32.pack(len(body)) + body + _U32.pack(zlib.crc32(body))


def read_frame_log(path: Path) -> FrameLog:
    """Every whole frame record of the camera log ``path``, up to the first that is short, has a
    bad magic or checksum, or does not follow its camera's last (row, time); RecordingError if
    the header itself is not whole."""
    where = str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise RecordingError(f"{where}: cannot read ({exc.strerror})") from None
    start = len(_LOG_MAGIC) + _U32.size
    if not data.startswith(_LOG_MAGIC) and not _LOG_MAGIC.startswith(data):  # not cut inside it
        raise RecordingError(f"{path.name}: not a camera log")
    if len(data) < start:
        raise RecordingError(f"{path.name}: its header is truncated")
    (length,) = _U32.unpack_from(data, len(_LOG_MAGIC))
    offset = start + length + _U32.size
    if len(data) < offset:
        raise RecordingError(f"{path.name}: its header is truncated")
    body = data[start : start + length]
    if _U32.unpack_from(data, start + length)[0] != zlib.crc32(body):
        raise RecordingError(f"{path.name}: its header fails its checksum")
    try:
        doc = json.loads(body)
        log = FrameLog(tuple(doc["cameras"]), tuple(int(n) for n in doc["shape"]), float(doc["rate"]))
    except (ValueError, TypeError, KeyError) as exc:
        raise RecordingError(f"{path.name}: its header is malformed ({exc})") from None
    largest = 2 * int(np.prod(log.shape)) + 1024  # deflate never grows data by more
    while offset + _FRAME.size <= len(data):
        magic, camera, row, time, size, crc = _FRAME.unpack_from(data, offset)
        chunk_at = offset + _FRAME.size
        if magic != _FRAME_MAGIC or camera >= len(log.names) or size > largest or chunk_at + size > len(data):
            break
        times = log.times[camera]
        if row != len(times) or not math.isfinite(time) or (times and time <= times[-1]):
            break
        if zlib.crc32(data[chunk_at : chunk_at + size]) != crc:
            break
        times.append(time)
        log.chunks[camera].append((chunk_at, size))
        offset = chunk_at + size
    log.torn = offset != len(data)
    return log


def _write_finished(log: FrameLog, source: Path, out: Path, dropped: int) -> None:
    """The HDF5 camera file ``out`` of what ``log`` (read from ``source``) holds: per camera
    ``frames`` (the chunks copied as they are) and ``time``, attributes ``rate`` and ``dropped``."""
    shape = log.shape
    with open(source, "rb") as src, h5py.File(out, "w") as f:
        group = f.create_group(CAMERAS_GROUP)
        for name, times, chunks in zip(log.names, log.times, log.chunks, strict=True):
            cam = group.create_group(name)
            cam.attrs["rate"] = log.rate
            cam.attrs["dropped"] = int(dropped)
            frames = cam.create_dataset(
                "frames",
                (len(times), *shape),
                np.uint8,
                maxshape=(None, *shape),
                chunks=(1, *shape),
                **FRAME_COMPRESSION,
            )
            for row, (offset, size) in enumerate(chunks):
                frames.id.write_direct_chunk((row, 0, 0, 0), os.pread(src.fileno(), size, offset))
            cam.create_dataset("time", data=np.asarray(times, dtype=np.float64))
    fsync_path(out)


def _publish(log: FrameLog, path: Path, dropped: int) -> None:
    """Make the camera file ``path`` from its log (written aside, then renamed) and remove the log."""
    part, new = partial_path(path), path.with_name(path.name + ".new")
    try:
        _write_finished(log, part, new, dropped)
        os.replace(new, path)
    finally:
        new.unlink(missing_ok=True)
    part.unlink(missing_ok=True)


class CameraFileWriter:
    """Appends frames of named cameras, (H, W, 3) uint8 each, to a new camera file for ``path``.

    rate: the cameras' nominal frame rate [Hz] (stored as an attribute); ``dropped`` per camera is
    stored on close: frames the camera could not take in time (the loop never waits for it).
    """

    def __init__(self, path: Path, names: tuple[str, ...], shape: tuple[int, int, int], rate: float) -> None:
        self.path = Path(path)
        self.names = tuple(names)
        self.shape = tuple(shape)
        self.count = 0
        self._log = FrameLog(self.names, self.shape, float(rate))
        part = partial_path(self.path)
        lock = lock_path(self.path)
        tmp = lock.with_name(lock.name + ".new")
        self._lock = self._fd = None
        try:
            # Locked before it has its name: a reader never sees it unlocked while it is written.
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.rename(tmp, lock)
            self._lock = fd
            self._fd = os.open(part, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            self._offset = self._write(_log_header(self.names, self.shape, rate), 0)
        except OSError as exc:
            self._release()
            raise RecordingError(f"{self.path}: cannot create the camera file ({exc})") from None

    def _write(self, data: bytes, offset: int) -> int:
        """Append ``data`` at ``offset`` (the log's end); returns the new end."""
        view = memoryview(data)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
        return offset + len(data)

    def append(self, time: float, images: dict[str, np.ndarray]) -> None:
        """One frame of every camera, taken at ``time`` [s] on the recording's clock; in the log
        (as far as a kill of this process goes: no fsync) when it returns."""
        records, at = [], self._offset
        for camera, name in enumerate(self.names):
            image = np.ascontiguousarray(images[name], dtype=np.uint8)
            if image.shape != self.shape:
                raise RecordingError(f"camera '{name}': a frame of {image.shape}, not {self.shape}")
            chunk = zlib.compress(image.data, 1)
            head = _FRAME.pack(_FRAME_MAGIC, camera, self.count, float(time), len(chunk), zlib.crc32(chunk))
            records += (head, chunk)
            self._log.times[camera].append(float(time))
            self._log.chunks[camera].append((at + len(head), len(chunk)))
            at += len(head) + len(chunk)
        self._offset = self._write(b"".join(records), self._offset)  # one write for the instant
        self.count += 1

    def close(self, dropped: int = 0, keep: bool = True) -> None:
        """Finish the file (``dropped``: frames not taken in time, the same for every camera) and
        give it its name; ``keep`` False deletes it instead (a discarded take)."""
        if self._lock is None:
            return
        try:
            os.close(self._fd)
            self._fd = None
            if keep:
                _publish(self._log, self.path, dropped)
            else:
                partial_path(self.path).unlink(missing_ok=True)
        finally:
            self._release()

    def _release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None
        if self._lock is not None:
            lock_path(self.path).unlink(missing_ok=True)
            os.close(self._lock)
            self._lock = None


def camera_file_state(path: Path) -> str:
    """The camera file ``path`` is FINISHED (``path`` exists), WRITING (its writer holds the
    lock), CUT (its writer let go without finishing it: it died; ``<path>.part`` is the log of
    what it wrote) or ABSENT (not begun, or gone)."""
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


def finish_cut_camera_file(path: Path) -> int:
    """Finish the camera file ``path`` whose writer died (CUT) from the whole frames of its log;
    returns the frames per camera. RecordingError (and nothing changed) if the log's header is
    not whole, or the log holds bytes but not one whole frame."""
    log = read_frame_log(partial_path(path))
    if log.frames == 0 and log.torn:
        raise RecordingError(f"{partial_path(path).name}: holds no readable frame")
    _publish(log, path, dropped=0)  # unknown: the writer never told
    lock_path(path).unlink(missing_ok=True)
    return log.frames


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
) -> int:
    """Copy the camera streams of ``camera_file`` into the recording file ``recording``
    (atomically replaced); frames before ``first_time`` [s] (the take's first tick) and after the
    recording's end are left out, so every frame lies within the recording. Returns the frames
    copied per camera.

    A segment edit's child: ``source_time`` = (take time, parent time) [s] of the take's rows maps
    the frames onto the parent's clock; only those inside ``span`` [s] (the spliced stretch) are
    kept, and ``parent``'s own frames of the same camera fill the rest.
    """
    tmp = temporary_path(recording.parent, recording.stem)
    copied = 0
    try:
        shutil.copyfile(recording, tmp)
        with h5py.File(camera_file, "r") as src, h5py.File(tmp, "r+") as dst:
            if CAMERAS_GROUP in dst:
                raise RecordingError(f"{recording}: already has cameras")
            start, end = float(dst["time"][0]), float(dst["time"][-1])
            parent_file = h5py.File(parent, "r") if parent is not None else None
            try:
                for name, cam in src[CAMERAS_GROUP].items():
                    times = cam["time"][()]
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

    A camera file whose writer died (CUT: the camera process, or the whole take, was killed) is
    finished from the whole frames of its log first. The camera file is removed once its frames
    are in the recording or it held none; a log with not one readable frame is kept as
    ``….broken``. Waits ``timeout`` [s] for a file not begun (0 in a recovery: the take is dead,
    whatever was begun is there).
    """
    state = settle_camera_file(camera_file, timeout)
    if state == ABSENT:
        remove_camera_file(camera_file)  # a stale lock, at most
        if timeout <= 0:
            return 0, f"saved without cameras: its camera file {camera_file.name} is missing"
        why = f"no camera file within {timeout:g} s (the camera process did not start?)"
        return 0, f"saved without cameras: {why}"
    cut = state == CUT
    if cut:
        try:
            finish_cut_camera_file(camera_file)
        except (OSError, RecordingError) as exc:
            kept = keep_broken(camera_file)
            return 0, f"saved without cameras: {exc}; kept as {kept.name}"
    try:
        with h5py.File(camera_file, "r") as f:
            group = f[CAMERAS_GROUP]
            names = list(group)
            dropped = max((int(group[n].attrs.get("dropped", 0)) for n in names), default=0)
            taken = {n: int(group[n]["time"].shape[0]) for n in names}
            rates = {n: float(group[n].attrs.get("rate", 0.0)) for n in names}
        seconds = _take_seconds(recording, mapping.get("source_time"))
        copied = attach_cameras(recording, camera_file, first_time=0.0, **mapping)
    except (OSError, KeyError, RecordingError) as exc:
        return 0, f"saved without cameras: {exc}"
    finally:
        remove_camera_file(camera_file)
    if copied == 0:
        return 0, "saved without cameras: no frame was taken"
    late = f", {dropped} dropped (too slow)" if dropped else ""
    if cut:
        late += " (its camera process was killed: the frames it wrote)"
    line = f"cameras: {copied} frames of {', '.join(names)}{late}"
    # the take's own frames against its camera's rate: said once, here (the take's line and log)
    warnings = [sparse_warning(n, taken[n], seconds, rates[n], dropped) for n in names]
    sparse = [w for w in warnings if w is not None]
    if sparse:
        log.warning("%s: %s", recording.name, "; ".join(sparse))
        line += "; " + "; ".join(sparse)
    return copied, line


def _take_seconds(recording: Path, source_time: tuple[np.ndarray, np.ndarray] | None) -> float:
    """How long [s] the take ran that the camera file is of: a segment edit's own rows (its take
    time), else the saved recording's time."""
    if source_time is not None:
        take = np.asarray(source_time[0], dtype=float)
        return float(take[-1] - take[0]) if len(take) else 0.0
    with h5py.File(recording, "r") as f:
        time = f["time"]
        return float(time[-1] - time[0]) if time.shape[0] else 0.0
