"""The journal of a take in progress: what survives a kill -9 of the control-loop process.

File layout (little-endian), ``<data folder>/.takes/<id>.take``::

    header   b"RTTAKE01" | uint32 n | n bytes of UTF-8 JSON | uint32 crc32(JSON)
    block*   b"RTB1" | uint32 rows | uint32 crc32(payload) | uint64 first_row | payload

The header (metadata, units, joint names, rate, row width, and the take's camera file when it has
one: its name when it lies beside the journal, else its path) is written to a temporary file,
fsync'd and renamed into place before the first tick, so it is never torn. Each block's payload is
``rows`` × ``width`` float64: one row per tick, ``[time, per unit (angle, velocity,
reaction_torque, torque_ref), command (angle, velocity, torque), scalars]``, each group
``n_joints`` wide; the header's ``scalars`` names the per-tick scalars (ReTouch: α), one float each.
Blocks are only appended; reading stops at the first block that is short, has a bad magic, a bad
CRC or the wrong first_row, so a torn last block costs that block and nothing before it.

:meth:`TakeWriter.append` only copies one row into a preallocated buffer (a few µs, no I/O). A full
block, or one older than :data:`FLUSH_INTERVAL` of wall time, is handed to a background thread
that writes it and fsyncs, so a kill -9 loses at most the rows not yet handed over plus those in
the queue (≤ 2 × FLUSH_INTERVAL at the loop's rate). The writer holds an exclusive ``flock`` on
the journal, so recovery never touches a take that is still being written.
"""

from __future__ import annotations

import fcntl
import json
import os
import queue
import struct
import threading
import time as _time
import zlib
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from retouch_console.backend.store.atomic import fsync_path
from retouch_console.backend.store.recording import (
    COMMAND_SIGNALS,
    SCALARS,
    UNIT_SIGNALS,
    UNITS,
    CommandTrack,
    Recording,
    RecordingMeta,
    UnitTrack,
)
from retouch_console.backend.store.validate import check_meta, check_rate, fail
from retouch_console.errors import RecordingError, RefusedError

JOURNAL_MAGIC = b"RTTAKE01"
BLOCK_MAGIC = b"RTB1"
JOURNAL_SUFFIX = ".take"
_BLOCK = struct.Struct("<4sIIQ")
_U32 = struct.Struct("<I")
#: Wall time [s] after which a partly filled block is handed to the writer thread.
FLUSH_INTERVAL = 0.25
#: What a journal that cannot be written keeps: every block written before, for the store's
#: recovery (the journal is never deleted on that path; only :meth:`TakeWriter.abort` deletes).
KEPT = "the take so far is kept for recovery"


@dataclass(frozen=True)
class TakeLayout:
    """Which units a take holds and how wide its rows are. scalars: per-tick scalar signals (among
    :data:`SCALARS`) that follow the command in every row, one float each."""

    units: tuple[str, ...]
    joint_names: tuple[str, ...]
    rate: float
    scalars: tuple[str, ...] = ()

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    @property
    def width(self) -> int:
        """Floats per row: time, 4 signals per unit, 3 command signals, the scalars."""
        signals = (len(UNIT_SIGNALS) * len(self.units) + len(COMMAND_SIGNALS)) * self.n_joints
        return 1 + signals + len(self.scalars)

    def to_recording(self, rows: np.ndarray, meta: RecordingMeta) -> Recording:
        """Rows (N, width) as a Recording (arrays copied, contiguous)."""
        n = self.n_joints
        columns = iter(range(1, self.width - len(self.scalars), n))

        def take() -> np.ndarray:
            start = next(columns)
            return np.ascontiguousarray(rows[:, start : start + n])

        units = {u: UnitTrack(**{s: take() for s in UNIT_SIGNALS}) for u in self.units}
        command = CommandTrack(**{s: take() for s in COMMAND_SIGNALS})
        first = self.width - len(self.scalars)
        scalars = {name: np.ascontiguousarray(rows[:, first + k]) for k, name in enumerate(self.scalars)}
        return Recording(
            np.ascontiguousarray(rows[:, 0]), self.rate, self.joint_names, units, command, meta, **scalars
        )


def _json_default(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"cannot store {type(value).__name__} in a journal header")


def encode_header(meta: RecordingMeta, layout: TakeLayout, cameras: str | None = None) -> bytes:
    """The journal's header; ``cameras``: the take's camera file as :func:`camera_reference` gives."""
    doc = {
        "format": "retouch-console take journal",
        "version": 1,
        "meta": asdict(meta),
        "units": list(layout.units),
        "joint_names": list(layout.joint_names),
        "rate": layout.rate,
        "scalars": list(layout.scalars),
        "width": layout.width,
    }
    if cameras is not None:  # absent from journals without cameras and those written before
        doc["cameras"] = cameras
    body = json.dumps(doc, default=_json_default).encode()
    return JOURNAL_MAGIC + _U32.pack(len(body)) + body + _U32.pack(zlib.crc32(body))


def camera_reference(journal: Path, cameras: Path) -> str:
    """How a journal names its take's camera file: the bare name when it lies in the journal's
    folder (the usual place: the folder may move), else the whole path."""
    cameras = Path(cameras)
    if cameras.parent.resolve() == journal.parent.resolve():
        return cameras.name
    return str(cameras.resolve())


def _header_doc(data: bytes, where: str) -> tuple[dict, int]:
    """The header's JSON document and the offset of the first block; RecordingError if it is bad."""
    if data[: len(JOURNAL_MAGIC)] != JOURNAL_MAGIC:
        raise fail(where, "not a take journal")
    start = len(JOURNAL_MAGIC) + _U32.size
    if len(data) < start:
        raise fail(where, "journal header is truncated")
    (length,) = _U32.unpack_from(data, len(JOURNAL_MAGIC))
    end = start + length + _U32.size
    if len(data) < end:
        raise fail(where, "journal header is truncated")
    body = data[start : start + length]
    if _U32.unpack_from(data, start + length)[0] != zlib.crc32(body):
        raise fail(where, "journal header fails its checksum")
    try:
        doc = json.loads(body)
    except ValueError as exc:
        raise fail(where, f"journal header is malformed ({exc})") from None
    if not isinstance(doc, dict):
        raise fail(where, "journal header is malformed (not an object)")
    return doc, end


def journal_cameras(path: Path) -> Path | None:
    """The camera file a journal's take was writing its frames to (None: it names none, as a take
    without cameras or a journal written before takes named theirs, or its header is unreadable).
    Reads the header only."""
    try:
        with open(path, "rb") as f:
            head = f.read(len(JOURNAL_MAGIC) + _U32.size)
            if len(head) < len(JOURNAL_MAGIC) + _U32.size:
                return None
            (length,) = _U32.unpack_from(head, len(JOURNAL_MAGIC))
            data = head + f.read(length + _U32.size)
        doc, _ = _header_doc(data, str(path))
    except (OSError, RecordingError):
        return None
    name = doc.get("cameras")
    if not isinstance(name, str) or not name or "\0" in name:
        return None
    return path.parent / name  # an absolute path stays itself


def decode_header(data: bytes, where: str) -> tuple[RecordingMeta, TakeLayout, int]:
    """Metadata, layout and the offset of the first block; RecordingError if the header is bad."""
    doc, end = _header_doc(data, where)
    try:
        meta = RecordingMeta(**doc["meta"])
        layout = TakeLayout(
            tuple(doc["units"]),
            tuple(doc["joint_names"]),
            check_rate(where, doc["rate"]),
            tuple(doc.get("scalars", ())),  # absent from journals written before per-tick α
        )
        if not all(isinstance(n, str) for n in (*layout.units, *layout.joint_names)):
            raise ValueError("units and joint names must be strings")
        if not all(name in SCALARS for name in layout.scalars) or len(set(layout.scalars)) != len(
            layout.scalars
        ):
            raise ValueError(f"per-tick scalars must be distinct, among {', '.join(SCALARS)}")
    except (ValueError, TypeError, KeyError, AttributeError) as exc:
        raise fail(where, f"journal header is malformed ({exc})") from None
    check_meta(meta, where)
    if doc.get("width") != layout.width:
        raise fail(where, "journal header's row width does not match its units and joints")
    return meta, layout, end


def read_journal(path: Path) -> tuple[RecordingMeta, TakeLayout, np.ndarray, bool]:
    """Everything a journal holds: metadata, layout, the rows of every intact block (N, width),
    and whether anything after them was discarded (a torn or corrupt tail)."""
    where = str(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise fail(where, f"cannot read ({exc.strerror})") from None
    meta, layout, offset = decode_header(data, where)
    row_bytes = layout.width * 8
    blocks, n_rows = [], 0
    while offset + _BLOCK.size <= len(data):
        magic, rows, crc, first = _BLOCK.unpack_from(data, offset)
        payload_end = offset + _BLOCK.size + rows * row_bytes
        if magic != BLOCK_MAGIC or first != n_rows or payload_end > len(data):
            break
        payload = data[offset + _BLOCK.size : payload_end]
        if zlib.crc32(payload) != crc:
            break
        blocks.append(np.frombuffer(payload, dtype="<f8").reshape(rows, layout.width))
        n_rows += rows
        offset = payload_end
    rows = np.concatenate(blocks) if blocks else np.empty((0, layout.width))
    return meta, layout, rows, offset != len(data)


def valid_prefix(rows: np.ndarray) -> int:
    """How many leading rows are usable: finite, with strictly increasing time."""
    bad = ~np.isfinite(rows).all(axis=1)
    if rows.shape[0] > 1:
        bad[1:] |= np.diff(rows[:, 0]) <= 0
    return int(np.argmax(bad)) if bad.any() else rows.shape[0]


def journal_to_recording(path: Path) -> tuple[Recording | None, bool]:
    """The recording a journal holds (its valid prefix; None when empty) and whether it is cut
    short (torn tail, a non-finite row, time going backwards)."""
    meta, layout, rows, torn = read_journal(path)
    keep = valid_prefix(rows)
    cut = torn or keep < rows.shape[0]
    if keep == 0:
        return None, cut
    return layout.to_recording(rows[:keep], meta), cut


class TakeWriter:
    """Journals one take, tick by tick, then publishes it as a recording (see module docs).

    Made by :meth:`RecordingStore.begin_take`. Call :meth:`append` (or :meth:`append_tick`) once
    per control tick from the loop, then :meth:`finish` (save, returns the name) or
    :meth:`abort` (discard). Not thread-safe: one caller appends.
    """

    def __init__(
        self,
        path: Path,
        meta: RecordingMeta,
        layout: TakeLayout,
        publish: Callable[[Recording, Path | None], tuple[str, str | None]],
        *,
        flush_interval: float = FLUSH_INTERVAL,
        cameras: Path | None = None,
    ) -> None:
        unknown = [u for u in layout.units if u not in UNITS]
        if unknown or "follower" not in layout.units or len(set(layout.units)) != len(layout.units):
            raise RecordingError(f"take units {list(layout.units)} must include the follower, from {UNITS}")
        check_rate(str(path), layout.rate)
        if layout.n_joints == 0:
            raise RecordingError(f"{path}: a take needs joint names")
        if not all(name in SCALARS for name in layout.scalars) or len(set(layout.scalars)) != len(
            layout.scalars
        ):
            raise RecordingError(f"{path}: per-tick scalars {list(layout.scalars)} must be among {SCALARS}")
        self.path, self.meta, self.layout = path, meta, layout
        self._publish = publish
        self.cameras = cameras  # the take's camera file, if its cameras run
        self.camera_note: str | None = None  # what became of them, once saved
        self._flush_interval = flush_interval
        self._capacity = max(1, int(np.ceil(flush_interval * layout.rate)))
        try:
            reference = None if cameras is None else camera_reference(path, cameras)
            self._fd = self._create(path, encode_header(meta, layout, reference))
        except OSError as exc:
            raise RecordingError(f"{path}: cannot start the take's journal ({exc.strerror or exc})") from None
        except TypeError as exc:  # a parameter JSON cannot hold
            raise RecordingError(f"{path}: {exc}") from None
        self._zeros = np.zeros(layout.n_joints)
        self._free: queue.SimpleQueue[np.ndarray] = queue.SimpleQueue()
        self._queue: queue.SimpleQueue[tuple[np.ndarray, int] | threading.Event | None] = queue.SimpleQueue()
        self._buf = self._new_buffer()
        self._fill = 0
        self._rows = 0
        self._block_started = _time.monotonic()
        self._error: BaseException | None = None
        self._closed = False
        self._thread = threading.Thread(target=self._write_loop, name="take-journal", daemon=True)
        self._thread.start()

    @staticmethod
    def _create(path: Path, header: bytes) -> int:
        """Write the header to a locked temporary file, fsync, rename into place; return the fd
        (the lock stays with it, so no recovery can take the journal from the first instant)."""
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(path.name + ".tmp")
        fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
            os.write(fd, header)
            os.fsync(fd)
            os.rename(tmp, path)
            fsync_path(path.parent)
        except BaseException:
            os.close(fd)
            tmp.unlink(missing_ok=True)
            raise
        return fd

    def _new_buffer(self) -> np.ndarray:
        try:
            return self._free.get_nowait()
        except queue.Empty:
            return np.empty((self._capacity, self.layout.width))

    @property
    def n_rows(self) -> int:
        """Ticks appended so far."""
        return self._rows + self._fill

    def append(
        self,
        time: float,
        units: Mapping[str, Sequence[np.ndarray]],
        command: Sequence[np.ndarray],
        scalars: Sequence[float] = (),
    ) -> None:
        """One tick: ``time`` [s]; ``units[u]`` = (angle, velocity, reaction_torque, torque_ref)
        for every unit of the take; ``command`` = (angle, velocity, torque); each (n_joints,);
        ``scalars``: one value per :attr:`TakeLayout.scalars` (the ReTouch α of this tick).
        Copies into memory only; raises RecordingError if the journal cannot be written."""
        if self._closed:
            raise RefusedError(f"{self.path.name}: take already finished")
        row = self._buf[self._fill]
        row[0] = time
        parts: list[np.ndarray] = []
        for unit in self.layout.units:
            parts.extend(units[unit])
        parts.extend(command)
        count = len(self.layout.scalars)
        if len(scalars) != count:
            raise RecordingError(
                f"{self.path.name}: a row needs {count} per-tick scalar(s) {list(self.layout.scalars)}"
            )
        if count:
            np.concatenate(parts, out=row[1 : self.layout.width - count])
            row[self.layout.width - count :] = scalars
        else:
            np.concatenate(parts, out=row[1:])
        self._fill += 1
        if self._fill == self._capacity or _time.monotonic() - self._block_started >= self._flush_interval:
            self._hand_over()

    def append_rows(self, rows: np.ndarray) -> None:
        """Many ticks at once, already in the journal's row layout: (k, width) float64, each row
        ``[time, per unit (angle, velocity, reaction_torque, torque_ref), command (angle,
        velocity, torque), scalars]`` with units in :attr:`layout` order. One copy per block, no
        I/O."""
        if self._closed:
            raise RefusedError(f"{self.path.name}: take already finished")
        rows = np.asarray(rows, dtype=np.float64)
        if rows.ndim != 2 or rows.shape[1] != self.layout.width:
            raise RecordingError(
                f"{self.path.name}: rows must have shape (k, {self.layout.width}), not {rows.shape}"
            )
        done = 0
        while done < rows.shape[0]:
            count = min(self._capacity - self._fill, rows.shape[0] - done)
            self._buf[self._fill : self._fill + count] = rows[done : done + count]
            self._fill += count
            done += count
            if (
                self._fill == self._capacity
                or _time.monotonic() - self._block_started >= self._flush_interval
            ):
                self._hand_over()

    def append_tick(self, time: float, result: Any, scalars: Sequence[float] = ()) -> None:
        """One tick from a controller's ``TickResult`` (its ``responses``, ``torque_ref`` and
        ``command``), and the per-tick ``scalars``. A unit with no torque reference (a recording)
        stores zeros."""
        torque_ref = result.torque_ref
        units = {}
        for unit in self.layout.units:
            r = result.responses[unit]
            units[unit] = (r.angle, r.velocity, r.reaction_torque, torque_ref.get(unit, self._zeros))
        c = result.command
        self.append(time, units, (c.angle, c.velocity, c.torque), scalars)

    def _hand_over(self) -> None:
        if self._fill:
            self._queue.put((self._buf, self._fill))
            self._rows += self._fill
            self._buf, self._fill = self._new_buffer(), 0
        self._block_started = _time.monotonic()
        if self._error is not None:
            raise self.failure()

    def flush(self, timeout: float = 10.0) -> None:
        """Hand over every row appended so far and wait [s] until it is written and fsync'd
        (for a pause, or a test; the loop never needs it)."""
        if self._closed:
            raise RefusedError(f"{self.path.name}: take already finished")
        self._hand_over()
        done = threading.Event()
        self._queue.put(done)
        if not done.wait(timeout):
            raise fail(str(self.path), f"journal not written within {timeout:g} s")
        if self._error is not None:
            raise self.failure()

    def failure(self) -> RecordingError:
        """The error of a journal that cannot be written: the system's reason, and that what
        was written stays (one line)."""
        reason = getattr(self._error, "strerror", None) or self._error
        return fail(str(self.path), f"journal cannot be written ({reason}); {KEPT}")

    def _write_loop(self) -> None:
        """Background: write handed-over blocks, then fsync once per batch."""
        first_row = 0
        while True:
            item = self._queue.get()
            batch = [item]
            while True:
                try:
                    batch.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            stop = False
            waiting = []
            for entry in batch:
                if entry is None:
                    stop = True
                    continue
                if isinstance(entry, threading.Event):
                    waiting.append(entry)
                    continue
                buf, rows = entry
                if self._error is None:
                    try:
                        payload = buf[:rows].astype("<f8", copy=False).tobytes()
                        head = _BLOCK.pack(BLOCK_MAGIC, rows, zlib.crc32(payload), first_row)
                        os.write(self._fd, head + payload)
                        first_row += rows
                    except OSError as exc:
                        self._error = exc
                self._free.put(buf)
            if self._error is None:
                try:
                    os.fsync(self._fd)
                except OSError as exc:
                    self._error = exc
            for event in waiting:
                event.set()
            if stop:
                return

    def _stop(self) -> None:
        if self._closed:
            raise RefusedError(f"{self.path.name}: take already finished")
        self._closed = True
        if self._fill:
            self._queue.put((self._buf, self._fill))
            self._rows += self._fill
            self._fill = 0
        self._queue.put(None)
        self._thread.join()

    def finish(self, stopped: str | None = None) -> str:
        """Write out the last rows and save the take as a recording; return its name.

        The journal is read back (the same path a recovery takes), cut at the first unusable
        row (non-finite, time not increasing; marked incomplete then), saved atomically, and only
        then removed. If saving fails the journal stays for ``recover``. stopped: the reason a
        safe stop cut the take short; the recording is then marked incomplete with outcome
        ``"safe stop: <reason>"``.
        """
        self._stop()
        try:
            if self._error is not None:
                raise self.failure()
            rec, cut = journal_to_recording(self.path)
            if rec is None:
                self.path.unlink(missing_ok=True)
                raise RecordingError(f"{self.path.name}: take has no usable samples; nothing saved")
            changes: dict[str, Any] = {"incomplete": rec.meta.incomplete or cut}
            if stopped is not None:
                changes.update(incomplete=True, outcome=f"safe stop: {stopped}")
            name, self.camera_note = self._publish(rec.with_meta(**changes), self.cameras)
            self.path.unlink(missing_ok=True)
            fsync_path(self.path.parent)
            return name
        finally:
            os.close(self._fd)

    def keep_for_recovery(self) -> None:
        """The journal cannot be written (a full disk): stop, close it, keep what fitted on disk.

        The journal's lock goes with its file descriptor, so a recovery may take it from now on.
        """
        if not self._closed:
            self._stop()
            os.close(self._fd)

    def abort(self) -> None:
        """Discard the take: stop the writer and delete the journal (the camera process deletes
        a discarded take's camera file itself)."""
        self._stop()
        self.path.unlink(missing_ok=True)
        os.close(self._fd)
