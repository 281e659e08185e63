"""The data folder of recordings: list, inspect, load, save, derive, journal takes, recover.

Nothing here modifies an existing recording: every operation that makes data writes a new file
atomically under a new name (:mod:`retouch_console.backend.store.atomic`).
"""

from __future__ import annotations

import fcntl
import logging
import math
import os
import re
import secrets
import stat
import time as _time
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np

from retouch_console.backend.store import csv_io, labels
from retouch_console.backend.store.atomic import write_new
from retouch_console.backend.store.derive import retime_recording, splice_recording
from retouch_console.backend.store.files import (
    kind_of,
    refuse_inside,
    regular_file,
    replaceable_file,
)
from retouch_console.backend.store.h5file import read_h5, read_header, write_h5
from retouch_console.backend.store.info import RecordingInfo, summary_lines
from retouch_console.backend.store.journal import (
    JOURNAL_SUFFIX,
    TakeLayout,
    TakeWriter,
    journal_cameras,
    journal_to_recording,
)
from retouch_console.backend.store.paths import (
    CAMERA_SUFFIX,
    SUFFIX,
    check_name,
    is_recording_name,
    recording_path,
    resolve_data_dir,
)
from retouch_console.backend.store.recording import (
    COMMAND_SIGNALS,
    UNIT_SIGNALS,
    UNITS,
    Recording,
    RecordingMeta,
)
from retouch_console.backend.store.validate import check_recording, fail
from retouch_console.errors import RecordingError

log = logging.getLogger(__name__)

#: Sub-folder of the data folder holding journals of takes in progress.
JOURNAL_DIR = ".takes"
# A leftover journal header that never got renamed (a crash inside begin_take) is removed
# once it is older than this [s]; younger ones may belong to a take starting right now. So is a
# camera file no journal names (its take's journal is gone): the camera process may start a
# take's file a moment before the recorder makes its journal.
_STALE_TMP_SECONDS = 60.0
#: Fewest samples a speed-up may leave: fewer is no motion to replay, so it is refused.
MIN_SPED_UP_SAMPLES = 10
#: The largest recording [B, float64 in memory, as written: the file is not compressed] an edit
#: (speed-up, re-timing, a copy at ``--speed``) may make out of a smaller one: 256 MiB, about
#: 9 minutes of three units at 500 Hz. A recording is loaded whole, and resampling holds a few
#: copies of it, so a slow-down by ×0.001 would exhaust the memory or the disk; longer results
#: are made in steps a person can check (speed the parent up, or edit a shorter one).
MAX_EDIT_BYTES = 256 * 2**20
#: Bytes of one row besides the joints' columns: time, source_time, α (float64) and the mask.
_ROW_EXTRA_BYTES = 3 * 8 + 1


class RecordingStore:
    """Recordings in one folder (``root``; None = :func:`resolve_data_dir`'s choice).

    Opening a store recovers the journals of takes that were killed, with the camera frames
    their camera files hold (``recover=False`` skips it); the names recovered are in
    :attr:`recovered`, journals that could not be recovered and recovered takes that lost their
    cameras are described in :attr:`problems` (a journal or camera file that cannot be read is
    renamed ``*.broken``, never deleted). ``create=False``
    (read-only commands) refuses a folder that does not exist instead of creating it.
    """

    def __init__(
        self, root: str | os.PathLike | None = None, *, recover: bool = True, create: bool = True
    ) -> None:
        self.root = resolve_data_dir(root)
        if not create and not self.root.exists():
            raise RecordingError(f"{self.root}: no such data folder")
        try:
            self.root.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            raise RecordingError(f"{self.root}: cannot create the data folder ({exc.strerror})") from None
        if not self.root.is_dir():
            raise RecordingError(f"{self.root}: not a folder")
        self.journal_dir = self.root / JOURNAL_DIR
        self.problems: list[str] = []
        self._info_cache: dict[str, tuple[tuple[int, int, int], RecordingInfo]] = {}
        self.recovered: list[str] = self.recover() if recover else []

    def check_writable(self) -> None:
        """RecordingError unless a new file can be made in the folder (checked before a take)."""
        probe = self.root / f".write-check-{os.getpid()}-{secrets.token_hex(3)}"
        try:
            probe.write_bytes(b"")
            probe.unlink()
        except OSError as exc:
            raise RecordingError(f"{self.root}: cannot write to the data folder ({exc.strerror})") from None

    # ---- reading -------------------------------------------------------------------------

    def path(self, name: str) -> Path:
        """The file of recording ``name`` (checked to lie in the data folder)."""
        return recording_path(self.root, name)

    def names(self) -> list[str]:
        """Names of all recordings, sorted (auto names start with their date, so: oldest first)."""
        try:
            entries = list(self.root.iterdir())
        except OSError as exc:
            raise RecordingError(f"{self.root}: cannot list the data folder ({exc.strerror})") from None
        return sorted(
            p.name[: -len(SUFFIX)] for p in entries if p.name.endswith(SUFFIX) and not p.name.startswith(".")
        )

    def exists(self, name: str) -> bool:
        return self.path(name).exists()

    def info(self, name: str) -> RecordingInfo:
        """Metadata of one recording, from attributes and shapes only; errors end up in ``error``.

        Cached per file identity (inode, size, mtime): recordings are never modified in place,
        so a repeated listing costs one ``stat`` per file.
        """
        path = self.path(name)
        stem = check_name(name)
        try:
            st = path.stat()
            key, size = (st.st_ino, st.st_size, st.st_mtime_ns), st.st_size
        except OSError:
            key, size = None, 0
        cached = self._info_cache.get(stem)
        if key is not None and cached is not None and cached[0] == key:
            return cached[1]
        try:
            meta, rate, joints, units, n = read_header(path, stem)
            info = RecordingInfo(stem, path, size, meta, rate, n, tuple(units), joints)
        except RecordingError as exc:
            info = RecordingInfo(stem, path, size, error=str(exc))
        if key is not None:
            self._info_cache[stem] = (key, info)
        return info

    def list(self) -> list[RecordingInfo]:
        """Every recording's metadata, without reading any array (cheap for thousands of files).

        Never fails for one file: each ``*.h5`` is a recording or an entry with ``error`` set (a
        name the store would not give, a FIFO or folder, a link leading outside, a broken file);
        nothing but a regular file is ever opened."""
        return [self._listed(stem) for stem in self.names()]

    def _listed(self, stem: str) -> RecordingInfo:
        path = self.root / (stem + SUFFIX)
        if not is_recording_name(stem):
            try:
                size = path.lstat().st_size
            except OSError:
                size = 0
            return RecordingInfo(
                stem, path, size, error="not a valid recording name (letters, digits, '.', '_' and '-';"
                " rename the file to use it)"
            )
        try:
            return self.info(stem)
        except RecordingError as exc:  # a link that leads outside the folder
            return RecordingInfo(stem, path, 0, error=str(exc))

    def load(self, name: str, joint_names: Sequence[str] | None = None) -> Recording:
        """Read and validate a recording; with ``joint_names``, also check it is for those joints."""
        path = self.path(name)
        rec = read_h5(path, check_name(name))
        if joint_names is not None and tuple(joint_names) != rec.joint_names:
            raise fail(str(path), f"recorded for joints {list(rec.joint_names)}, not {list(joint_names)}")
        return rec

    def inspect(self, name: str) -> list[str]:
        """A human summary (lines) of a validated recording."""
        return summary_lines(self.load(name), self.path(name))

    # ---- a curator's edits (labels.py: the data is never touched) --------------------------

    def set_labels(self, name: str, quality: str, notes: str = "", tags: Sequence[str] = ()) -> None:
        """Label recording ``name``: quality (accepted / rejected / unlabelled), notes, tags."""
        labels.set_labels(self.path(name), quality, notes, tags)

    def rename(self, old: str, new: str) -> str:
        """Rename a recording (refused if ``new`` is taken); its children's parent follows.
        Returns the new name as stored (``x.h5`` given is ``x``): show that one."""
        labels.rename(self.root, old, new, labels.children_of(self.list(), check_name(old)))
        return check_name(new)

    def trash(self, name: str) -> str:
        """Move a recording into the trash; returns its name there (:meth:`restore` undoes it)."""
        return labels.trash(self.root, name)

    def restore(self, trashed: str, name: str) -> str:
        """Bring ``trashed`` back from the trash as ``name``; returns the name as stored."""
        labels.restore(self.root, trashed, name)
        return check_name(name)

    def trashed(self) -> list[str]:
        """Names in the trash."""
        return labels.trashed(self.root)

    # ---- writing -------------------------------------------------------------------------

    def save(self, rec: Recording, name: str | None = None) -> str:
        """Write ``rec`` as a new recording and return its name. With ``name``, that exact name
        (RecordingError if it exists: nothing is overwritten); without, a fresh one from the
        creation time and operation (``20250501-120000-recorded``, then ``...-2``)."""
        if name is not None:
            stem = check_name(name)
            if self.path(stem).exists():
                raise RecordingError(f"{self.path(stem)}: already exists; nothing was overwritten")
            return self._save(rec, stem, strict=True)
        return self._save(rec, _auto_stem(rec.meta), strict=False)

    def _save(self, rec: Recording, stem: str, *, strict: bool) -> str:
        check_recording(rec, stem)
        # A derived name (PARENT-x3, then -2 ...) must stay within the name length limit.
        stem = check_name(stem if strict else stem[:112].rstrip(".-_"))

        def candidates() -> Iterator[Path]:
            yield self.path(stem)
            if not strict:
                for i in range(2, 10_000):
                    yield self.path(f"{stem}-{i}")

        def write(tmp: Path) -> None:
            write_h5(tmp, rec)

        taken = f"{self.path(stem)}: already exists; nothing was overwritten"
        try:
            final = write_new(self.root, stem, candidates(), write, taken)
        except OSError as exc:  # disk full, permissions: still one line, and nothing published
            raise RecordingError(f"{self.path(stem)}: cannot write ({_os_reason(exc)})") from None
        return final.name[: -len(SUFFIX)]

    def speed_up(self, name: str, k: float) -> str:
        """A new recording: ``name`` played ×k faster (every k-th tick, velocities × k, same tick
        period; non-integer k by resampling, see :mod:`retouch_console.backend.edits.speed_up`):
        the uniform re-timing. Lineage: parent = name, speed factor multiplied by k. The
        original is untouched."""
        from retouch_console.backend.edits.speed_up import sped_up_length
        from retouch_console.backend.edits.time_warp import SpeedProfile, check_factor

        k = check_factor(k)
        info = self.info(name)
        if info.error is None:
            self.check_edit_size(info, info.duration / k, f"speed-up ×{k:g}")
        if info.error is None and sped_up_length(info.n_samples, k) < MIN_SPED_UP_SAMPLES:
            left = sped_up_length(info.n_samples, k)
            raise RecordingError(
                f"speed-up ×{k:g} of '{name}' ({info.n_samples} samples) would leave {left},"
                f" fewer than {MIN_SPED_UP_SAMPLES}; choose a smaller factor"
            )
        parent = self.load(name)
        rec = retime_recording(parent, SpeedProfile.uniform(k), operation="sped-up")
        # 1e+06 has a '+', which no name may hold.
        return self._save(rec, f"{parent.meta.name}-x{float(k):g}".replace("+", ""), strict=False)

    def retime(self, name: str, profile) -> str:
        """A new recording: ``name`` re-timed by a ``SpeedProfile`` (:mod:`.edits.time_warp`), saved
        as ``NAME-rt``; the lineage keeps the profile, ``source_time`` the parent time of each row."""
        info = self.info(name)
        if info.error is None:
            profile.check_within(info.duration)
            self.check_edit_size(info, profile.child_duration(info.duration), "re-timing")
        parent = self.load(name)
        return self._save(retime_recording(parent, profile), f"{parent.meta.name}-rt", strict=False)

    def splice_take(self, take: Recording) -> str:
        """Save the child of a segment ReTouch ``take`` (see
        :func:`~retouch_console.backend.store.derive.splice_recording`) as ``PARENT-edit``."""
        if take.meta.parent is None:
            raise RecordingError("a segment take names no parent recording; nothing to splice into")
        parent = self.load(take.meta.parent)
        child = splice_recording(parent, take)
        return self._save(child, f"{parent.meta.name}-edit", strict=False)

    def _publish_take(self, rec: Recording, cameras: Path | None = None) -> tuple[str, str | None]:
        """Where a finished take goes: a segment ReTouch is spliced into its parent, any other
        take is saved as it is. ``cameras``: the take's camera file, whose frames then go into
        the saved file (a segment's onto the parent's clock, between the parent's own frames).
        Returns the name and, with cameras, one line on them."""
        meta = rec.meta
        spliced = meta.segment is not None and rec.source_time is not None and meta.operation == "retouched"
        name = self.splice_take(rec) if spliced else self._save(rec, _auto_stem(rec.meta), strict=False)
        if cameras is None:
            return name, None
        from retouch_console.backend.store.camera_file import attach_take_cameras

        mapping = {}
        if spliced:
            child = self.load(name)
            parent = self.load(rec.meta.parent)
            before = np.zeros(parent.n_samples, bool) if parent.edited is None else parent.edited
            newly = child.edited & ~before
            if newly.any():
                span = (float(child.time[newly][0]), float(child.time[newly][-1]))
            else:
                span = (float(child.time[0]), float(child.time[0]) - 1.0)  # nothing edited: none kept
            mapping = {
                "parent": self.path(rec.meta.parent),
                "source_time": (rec.time, rec.source_time),
                "span": span,
            }
        return name, attach_take_cameras(self.path(name), cameras, **mapping)

    def check_edit_size(self, info: RecordingInfo, seconds: float, what: str) -> None:
        """Refuse an edit of ``info`` that would write ``seconds`` of it and grow it beyond
        :data:`MAX_EDIT_BYTES`; the line says the rows, the size and the limit."""
        rate = info.rate or 0.0
        rows = seconds * rate if math.isfinite(seconds) else math.inf
        if rows <= (info.n_samples or 0):
            return  # never larger than what is already there
        per_row = row_bytes(len(info.units), len(info.joint_names))
        size = rows * per_row
        if size > MAX_EDIT_BYTES:
            raise RecordingError(
                f"{what} of '{info.name}' ({info.duration:.2f} s) would write {rows:.3g} rows"
                f" ({size / 2**20:.3g} MiB), more than an edit may write ({MAX_EDIT_BYTES / 2**20:g} MiB,"
                f" {MAX_EDIT_BYTES // per_row} rows of it); choose a larger factor or a shorter recording"
            )

    def check_outside(self, path: str | os.PathLike, what: str) -> None:
        """Refuse an output ``path`` that resolves to the data folder or anything inside it:
        recordings, journals, ``.takes``, the trash are the store's, never an export's, whatever
        ``--force`` says (links and ``..`` are resolved first)."""
        refuse_inside(path, self.root, what)

    # ---- CSV ------------------------------------------------------------------------------

    def export_csv(self, name: str, path: str | os.PathLike, *, force: bool = False) -> Path:
        """Write recording ``name`` as CSV to ``path`` (a file outside the store, the user's) with
        its sidecar ``NAME.meta.json``; an existing file is refused unless ``force``, and so is
        one that is not a regular file or lies in the data folder, with or without ``force``."""
        out = Path(path).expanduser()
        for target in (out, csv_io.sidecar_path(out)):
            self.check_outside(target, "export")
            replaceable_file(target)
        csv_io.write_csv(self.load(name), out, force=force)
        return out

    def import_csv(self, path: str | os.PathLike, name: str | None = None, **meta: str | float | None) -> str:
        """Import a CSV (see :mod:`csv_io`) as a new recording; returns its name."""
        return self.save_imported(read_csv_file(path, **meta), path, name)

    def save_imported(self, rec: Recording, path: str | os.PathLike, name: str | None = None) -> str:
        """Save ``rec``, read from the CSV ``path`` by :func:`read_csv_file`: as ``name``, else
        under a name made from the file's."""
        if name is None:
            return self._save(rec, check_name_from(Path(path).stem), strict=False)
        return self.save(rec, name)

    # ---- takes ---------------------------------------------------------------------------

    def begin_take(
        self,
        meta: RecordingMeta,
        units: Sequence[str],
        joint_names: Sequence[str],
        rate: float,
        *,
        scalars: Sequence[str] = (),
        cameras: Path | None = None,
    ) -> TakeWriter:
        """Start journaling a take. ``units`` in :data:`UNITS` order is how rows are laid out;
        ``rate`` [Hz] is the control rate; ``scalars``: per-tick scalar signals the take also
        records, among :data:`SCALARS` (ReTouch: ("alpha",)); ``cameras``: the camera file the
        take's frames are being written to (see ``camera_file.py``), put into the recording when
        it is saved. Finish with :meth:`TakeWriter.finish` (saves under ``meta.name``, or a fresh
        name if that is unset or taken) or :meth:`TakeWriter.abort`."""
        ordered = tuple(u for u in UNITS if u in units)
        if len(ordered) != len(tuple(units)):
            raise RecordingError(f"take units {list(units)} must be distinct and among {', '.join(UNITS)}")
        stem = _auto_stem(meta)
        path = self.journal_dir / f"{stem}-{os.getpid()}-{secrets.token_hex(3)}{JOURNAL_SUFFIX}"
        layout = TakeLayout(ordered, tuple(joint_names), float(rate), tuple(scalars))
        return TakeWriter(path, meta, layout, self._publish_take, cameras=cameras)

    def recover(self) -> list[str]:
        """Save every journal left by a killed take as a recording marked incomplete, with the
        frames its camera file holds (the header names it; journals written before that have
        none); returns the names made. Journals of live takes (locked by their writer) are left
        alone, and so is one whose camera file is still being written (for the next recovery).
        Camera files no journal names are removed once stale."""
        if not self.journal_dir.is_dir():
            return []
        names = []
        for path in sorted(self.journal_dir.glob(f"*{JOURNAL_SUFFIX}")):
            try:
                name = self._recover_one(path)
            except _SaveFailed as exc:  # a full disk: the journal is fine, keep it for next time
                problem = f"could not save {path.name} yet: {exc} (kept for the next recovery)"
                log.warning(problem)
                self.problems.append(problem)
                continue
            except RecordingError as exc:
                problem = f"could not recover {path.name}: {exc}"
                log.warning(problem)
                self.problems.append(problem)
                try:
                    path.rename(path.with_name(path.name + ".broken"))
                except OSError:
                    pass  # left in place; reported again next time
                continue
            if name is not None:
                log.warning("recovered an interrupted take as '%s' (marked incomplete)", name)
                names.append(name)
        for tmp in self.journal_dir.glob(f"*{JOURNAL_SUFFIX}.tmp"):
            try:
                if _time.time() - tmp.stat().st_mtime > _STALE_TMP_SECONDS:
                    tmp.unlink()
            except OSError:
                pass
        self._remove_orphan_cameras()
        return names

    def _remove_orphan_cameras(self) -> None:
        """Remove the camera files in the journal folder that no journal names (live, or kept as
        broken), that nobody writes and that are older than :data:`_STALE_TMP_SECONDS`."""
        from retouch_console.backend.store.camera_file import (
            WRITING,
            camera_file_of,
            camera_file_state,
            remove_camera_file,
        )

        try:
            entries = list(self.journal_dir.iterdir())
        except OSError:
            return
        claimed = set()
        for entry in entries:
            # is_file: stat, so a FIFO among them is never opened
            if entry.name.endswith((JOURNAL_SUFFIX, JOURNAL_SUFFIX + ".broken")) and entry.is_file():
                cameras = journal_cameras(entry)
                if cameras is not None:
                    claimed.add(cameras.name if cameras.parent == self.journal_dir else str(cameras))
        files: dict[str, list[Path]] = {}
        for entry in entries:
            base = camera_file_of(entry.name)
            if base is not None:
                files.setdefault(base, []).append(entry)
        now = _time.time()
        for base, parts in files.items():
            if base in claimed:
                continue
            try:
                stale = all(now - part.stat().st_mtime > _STALE_TMP_SECONDS for part in parts)
            except OSError:
                continue  # gone meanwhile
            if stale and camera_file_state(self.journal_dir / base) != WRITING:
                log.warning("removed a camera file whose take's journal is gone: %s", base)
                remove_camera_file(self.journal_dir / base)

    def _recover_one(self, path: Path) -> str | None:
        try:
            mode = os.stat(path).st_mode
            if not stat.S_ISREG(mode):  # a FIFO named like a journal would block the open for ever
                raise RecordingError(f"{kind_of(mode)}, not a regular file")
            # O_NONBLOCK as well: should it become a FIFO after the stat, open still returns
            fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
        except FileNotFoundError:
            return None  # finished meanwhile
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                return None  # a live take
            try:
                if os.fstat(fd).st_ino != os.stat(path).st_ino:
                    return None
            except FileNotFoundError:
                return None  # its writer finished and removed it while we waited
            rec, _ = journal_to_recording(path)
            cameras = self._take_cameras(path)
            if rec is None:
                path.unlink()
                if cameras is not None:
                    from retouch_console.backend.store.camera_file import remove_camera_file

                    remove_camera_file(cameras)  # frames of a take without one sample
                return None
            if cameras is not None:
                from retouch_console.backend.store.camera_file import WRITING, camera_file_state

                if camera_file_state(cameras) == WRITING:  # its camera process still runs
                    raise _SaveFailed(f"its camera file {cameras.name} is still being written")
            try:
                name = self._save(rec.with_meta(incomplete=True), _auto_stem(rec.meta), strict=False)
            except RecordingError as exc:
                raise _SaveFailed(str(exc)) from None
            if cameras is not None:
                self._recover_cameras(name, cameras)
            path.unlink()
            return name
        finally:
            os.close(fd)

    def _take_cameras(self, journal: Path) -> Path | None:
        """The camera file journal ``journal`` names, if it names one that can be a camera file."""
        cameras = journal_cameras(journal)
        if cameras is None:
            return None
        if not cameras.name.endswith(CAMERA_SUFFIX):  # never touch a file that is not one
            problem = f"{journal.name}: names '{cameras.name}' as its camera file, which is not one; ignored"
            log.warning(problem)
            self.problems.append(problem)
            return None
        return cameras

    def _recover_cameras(self, name: str, cameras: Path) -> None:
        """Put the frames the killed take's camera file holds into its recovered recording
        ``name``; a take that gets none is one line in :attr:`problems` (the recording stays)."""
        from retouch_console.backend.store.camera_file import put_take_cameras

        copied, line = put_take_cameras(self.path(name), cameras, timeout=0.0)
        if copied:
            log.warning("recovered take '%s': %s", name, line)
        else:
            reason = line.removeprefix("saved without cameras: ")
            problem = f"recovered '{name}' without cameras: {reason}"
            log.warning(problem)
            self.problems.append(problem)


def _os_reason(exc: OSError) -> str:
    """One line for an OSError (HDF5's are many lines, with the errno inside the text)."""
    if exc.errno:
        return os.strerror(exc.errno)
    found = re.search(r"errno = (\d+)", str(exc))
    if found:
        return os.strerror(int(found.group(1)))
    return " ".join(str(exc).split())[:200]


class _SaveFailed(RecordingError):
    """A journal that reads fine could not be saved (the disk is full): it is kept, not broken."""


def _auto_stem(meta: RecordingMeta) -> str:
    """``meta.name`` if set, else ``<created as YYYYmmdd-HHMMSS>-<operation>``."""
    if meta.name:
        return check_name(meta.name)
    digits = "".join(ch for ch in meta.created[:19] if ch.isdigit())
    stamp = f"{digits[:8]}-{digits[8:14]}" if len(digits) >= 14 else "recording"
    return f"{stamp}-{meta.operation}"


def row_bytes(n_units: int, n_joints: int) -> int:
    """Bytes one row of a recording holds: every unit's four signals and the three commands per
    joint (float64), and the per-row extras."""
    return 8 * n_joints * (len(UNIT_SIGNALS) * n_units + len(COMMAND_SIGNALS)) + _ROW_EXTRA_BYTES


def read_csv_file(path: str | os.PathLike, **meta: str | float | None) -> Recording:
    """A CSV read and checked (:func:`csv_io.read_csv`) after ``stat`` says it is a regular file,
    so nothing is written, nor a folder made, before a bad file is refused."""
    regular_file(path)
    rec = csv_io.read_csv(Path(path), **meta)
    check_recording(rec, check_name_from(Path(path).stem))
    return rec


def check_name_from(stem: str) -> str:
    """A valid recording name made from a foreign file's stem (odd characters become '-')."""
    cleaned = "".join(ch if ch.isalnum() and ch.isascii() or ch in "._-" else "-" for ch in stem).strip(".-_")
    return check_name(cleaned[:100] or "imported")
