"""Takes written off the loop: a row ring in shared memory and a recorder process that journals it.

Saving a take (reading the journal back, checking it, writing HDF5) holds the interpreter lock
for tens to hundreds of milliseconds, so the paced loop never does it. Per tick the loop copies
one row into a ring in shared memory (:class:`RowRing`, a few µs, never blocks); a recorder
process drains the ring every few milliseconds into the store's journaled ``TakeWriter``, and
saves finished takes there, in a thread of its own (a save never holds up the next take's
rows). A kill -9 of the loop loses the rows not yet drained (≤ 20 ms) on top of what the
journal may lose (≤ 2 × its flush interval).

Rows have the journal's layout: ``[time, per unit (angle, velocity, reaction_torque,
torque_ref), command (angle, velocity, torque), scalars]``, each group n_joints wide, units in
the store's order, then the take's per-tick scalars (ReTouch: α).
"""

from __future__ import annotations

import multiprocessing as mp
import queue
import threading
import time
import traceback
from multiprocessing import shared_memory

import numpy as np

from retouch_console.backend.store import UNITS
from retouch_console.errors import RecordingError, RetouchError

RING_ROWS = 8192  # ≥ 8 s at 1 kHz: the recorder may pause that long without losing a row
MAX_WIDTH = 1 + (4 * 3 + 3) * 16 + 4  # up to three units of 16 joints, and 4 per-tick scalars
DRAIN_INTERVAL = 0.005  # s between the recorder's drains


def may_hold_items(q) -> bool:
    """Whether a multiprocessing queue may hold an item (cheap enough for every tick).

    An empty ``get_nowait`` costs 15-30 µs (a lock and a poll of the queue's pipe); its size is
    one semaphore read. An item counted but not yet in the pipe is taken at the next look.
    Where the size is unknown (macOS), every look tries.
    """
    try:
        return q.qsize() > 0
    except NotImplementedError:
        return True


class RowRing:
    """Single-producer single-consumer ring of float64 rows in shared memory.

    Header: [written, read, width, dropped] as uint64; then RING_ROWS × MAX_WIDTH floats, then
    the take of every row (RING_ROWS uint64). The producer writes a row and only then advances
    ``written``; the consumer copies rows and only then advances ``read``. A full ring drops the
    row and counts it (the loop never waits). The take of a row lets the consumer tell one take's
    rows from the next one's, whenever it learns that the first has ended (:meth:`pop_take`).
    """

    def __init__(self, name: str | None = None, create: bool = False) -> None:
        size = 32 + 8 * RING_ROWS * MAX_WIDTH + 8 * RING_ROWS
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=size if create else 0)
        self.header = np.ndarray((4,), np.uint64, self.shm.buf, 0)
        self.rows = np.ndarray((RING_ROWS, MAX_WIDTH), np.float64, self.shm.buf, 32)
        self.takes = np.ndarray((RING_ROWS,), np.uint64, self.shm.buf, 32 + 8 * RING_ROWS * MAX_WIDTH)
        if create:
            self.header[:] = 0
            self.takes.fill(0)
            # Touch every page now: a page's first write costs a page fault (5-10 µs in a VM),
            # which the loop otherwise paid every other tick for the ring's first 16 s.
            self.rows.fill(0.0)

    @property
    def name(self) -> str:
        return self.shm.name

    def push(
        self,
        parts: list[np.ndarray],
        time_s: float,
        scalars: tuple[float, ...] = (),
        parts_width: int | None = None,
        take: int = 0,
    ) -> None:
        """Append one row: ``time_s``, the concatenated ``parts``, then ``scalars`` (producer side).

        parts_width: the parts' total length, when the caller knows it (saves summing it);
        take: the take the row belongs to (see :meth:`pop_take`)."""
        header = self.header
        written, read = int(header[0]), int(header[1])
        if written - read >= RING_ROWS:
            header[3] += 1
            return
        row = self.rows[written % RING_ROWS]
        row[0] = time_s
        if parts_width is None:
            parts_width = sum(part.shape[0] for part in parts)
        width = 1 + parts_width
        np.concatenate(parts, out=row[1:width])  # one call, not one slice assignment per part
        if scalars:
            row[width : width + len(scalars)] = scalars
        self.takes[written % RING_ROWS] = take
        header[0] = written + 1

    def pop_take(self, width: int, take: int = 0) -> np.ndarray:
        """The rows of take ``take`` written since the last call, (k, width) copied (consumer
        side). Rows of earlier takes before them are dropped (an aborted take's last ones); the
        first row of a later take ends them, and stays for that take."""
        written, read = int(self.header[0]), int(self.header[1])
        if written == read:
            return np.empty((0, width))
        index = np.arange(read, written) % RING_ROWS
        takes = self.takes[index]
        first = int(np.searchsorted(np.maximum.accumulate(takes), take))  # past the earlier takes'
        later = np.nonzero(takes[first:] != take)[0]
        end = first + (int(later[0]) if later.shape[0] else takes.shape[0] - first)
        out = self.rows[index[first:end], :width].copy()
        self.header[1] = read + end
        return out

    @property
    def dropped(self) -> int:
        return int(self.header[3])

    def close(self) -> None:
        self.header = self.rows = self.takes = None  # type: ignore[assignment]
        self.shm.close()


def recorder_main(data_root: str | None, ring_name: str, requests, replies) -> None:
    """The recorder process: begin / finish / abort takes on request, journal rows from the ring
    (any other request, such as the loop's first "start", is ignored).

    A finished take is saved by a thread of its own, in the order the takes finished, while this
    one goes on journaling the next take's rows: a save waits for the take's camera file (up to
    ``CAMERA_FILE_WAIT``) and copies its frames, longer than the ring holds rows (16 s at 500 Hz)
    if a camera process is stuck."""
    from retouch_console.backend.store import RecordingStore

    ring = RowRing(ring_name)
    store = RecordingStore(data_root, recover=False)
    writer, width, take = None, 0, 0
    saves: queue.Queue = queue.Queue()
    saver = threading.Thread(target=_save_takes, args=(saves, replies), name="saver")
    saver.start()

    def drain() -> None:
        """Journal the take's new rows. A journal that cannot be written (a full disk) ends the
        take here: what fitted stays in the journal, for the store's recovery, and the loop is
        told at once, by the take's ident (its take stops; a later finish or abort of it is a
        no-op here)."""
        nonlocal writer
        if writer is None:
            return
        rows = ring.pop_take(width, take)  # not the next take's, if its rows are there already
        if not rows.shape[0]:
            return
        try:
            writer.append_rows(rows)  # the ring's rows have the journal's layout
        except RetouchError as exc:
            failed, writer = writer, None
            failed.keep_for_recovery()
            replies.put(("error", take, str(exc)))

    while True:
        try:
            request = requests.get(timeout=DRAIN_INTERVAL)
        except queue.Empty:
            request = False
        drain()
        if request is False:
            continue
        if request is None:
            if writer is not None:
                writer.abort()
            saves.put(None)
            saver.join()  # pending saves finish
            ring.close()
            return
        kind, ident = request[0], request[1]
        try:
            if kind == "begin":
                meta, take_units, joint_names, rate, scalars, cameras = request[2:]
                writer = store.begin_take(
                    meta, take_units, joint_names, rate, scalars=scalars, cameras=cameras
                )
                width, take = writer.layout.width, ident
            elif kind == "finish" and writer is not None:
                expected, stopped = request[2], request[3]
                deadline = time.monotonic() + 2.0
                while writer is not None and writer.n_rows < expected and time.monotonic() < deadline:
                    drain()
                    time.sleep(DRAIN_INTERVAL)
                drain()
                if writer is not None:  # else its journal failed in the last drains, and was told
                    done, writer = writer, None
                    saves.put((done, ident, stopped))
            elif kind == "abort" and writer is not None:
                writer.abort()
                writer = None  # its rows still in the ring go with the next take's first drain
        except RetouchError as exc:
            writer = None
            replies.put(("error", ident, str(exc)))
        except Exception as exc:  # keep recording later takes; report this one
            traceback.print_exc()
            writer = None
            replies.put(("error", ident, f"{type(exc).__name__}: {exc}"))


def _save_takes(saves: queue.Queue, replies) -> None:
    """The recorder process's saver: finish each (writer, ident, stopped) of ``saves`` in turn
    (saved, its camera note, or the error) until None."""
    while (job := saves.get()) is not None:
        done, ident, stopped = job
        try:
            replies.put(("saved", ident, done.finish(stopped)))
            if done.camera_note is not None:
                replies.put(("note", ident, done.camera_note))
        except RetouchError as exc:
            replies.put(("error", ident, str(exc)))
        except Exception as exc:  # keep saving later takes; report this one
            traceback.print_exc()
            replies.put(("error", ident, f"{type(exc).__name__}: {exc}"))


class RemoteTake:
    """The loop's side of a take: same calls as the store's ``TakeWriter``, none of them blocking.

    :meth:`finish` returns None: the saved name arrives later through :meth:`Recorder.poll`.
    failure: why the take's journal cannot be written, once the recorder said so (set by
    :meth:`Recorder.poll`); from then on :meth:`append_tick` and :meth:`finish` raise it, as the
    store's writer does, and the recorder has kept the journal for recovery.
    """

    def __init__(self, recorder: Recorder, ident: int, units: tuple[str, ...], n: int) -> None:
        self.recorder, self.ident, self.units = recorder, ident, units
        self._ring = recorder.ring
        self._zeros = np.zeros(n)
        self._parts_width = (4 * len(units) + 3) * n
        self.n_rows = 0
        self.failure: str | None = None

    def append_tick(self, time_s: float, result, scalars: tuple[float, ...] = ()) -> None:
        """One tick's row: time [s], the tick's result (its arrays are never written again) and
        the take's per-tick scalars. RecordingError once the take's journal failed."""
        if self.failure is not None:
            raise RecordingError(self.failure)
        parts = []
        responses, torque_ref, zeros = result.responses, result.torque_ref, self._zeros
        for unit in self.units:
            r = responses[unit]
            parts += (r.angle, r.velocity, r.reaction_torque, torque_ref.get(unit, zeros))
        c = result.command
        parts += (c.angle, c.velocity, c.torque)
        self._ring.push(parts, time_s, scalars, self._parts_width, self.ident)
        self.n_rows += 1

    def finish(self, stopped: str | None = None) -> None:
        """Save the take (``stopped``: the reason a safe stop cut it short; it is marked so).
        RecordingError, and nothing asked of the recorder, once the take's journal failed."""
        self.recorder.closed(self)
        if self.failure is not None:
            raise RecordingError(self.failure)
        self.recorder.requests.put(("finish", self.ident, self.n_rows, stopped))
        return None

    def abort(self) -> None:
        self.recorder.closed(self)
        self.recorder.requests.put(("abort", self.ident))

    def keep_for_recovery(self) -> None:
        """End a take whose journal failed: the recorder kept the journal already (it found the
        failure), so nothing is asked of it."""
        self.recorder.closed(self)


class Recorder:
    """Starts the recorder process and hands out :class:`RemoteTake` objects (loop side)."""

    def __init__(self, data_root: str | None) -> None:
        ctx = mp.get_context("spawn")
        self.ring = RowRing(create=True)
        self.requests, self.replies = ctx.Queue(), ctx.Queue()
        self.process = ctx.Process(
            target=recorder_main,
            args=(data_root, self.ring.name, self.requests, self.replies),
            name="retouch-recorder",
            daemon=True,
        )
        self.process.start()
        # A queue's first put starts its feeder thread (4 ms, measured): here, not in the tick
        # that begins the first take. The recorder process ignores the request.
        self.requests.put(("start", 0))
        self._ids = 0
        self._open: RemoteTake | None = None  # the take begun and not yet finished or aborted

    def begin_take(self, meta, units, joint_names, rate, *, scalars=(), cameras=None) -> RemoteTake:
        """Start a take in the recorder process (the same arguments as the store's; ``cameras``:
        the take's camera file, attached there when the take is saved)."""
        if not self.process.is_alive():
            raise RecordingError("the recorder process is not running; cannot record")
        ordered = tuple(u for u in UNITS if u in units)
        self._ids += 1
        self.requests.put(
            ("begin", self._ids, meta, ordered, tuple(joint_names), float(rate), tuple(scalars), cameras)
        )
        self._open = RemoteTake(self, self._ids, ordered, len(joint_names))
        return self._open

    def closed(self, take: RemoteTake) -> None:
        """``take`` was finished or aborted: a failure of its journal now is a save's failure."""
        if self._open is take:
            self._open = None

    def poll(self) -> list[tuple]:
        """Replies that arrived: ("saved", id, name), ("note", id, line on the take's cameras),
        ("error", id, message) (never blocks). The failure of the open take's journal is not
        among them: it goes to that take (:attr:`RemoteTake.failure`), whose engine ends it and
        tells it, once."""
        out = []
        while may_hold_items(self.replies):
            try:
                reply = self.replies.get_nowait()
            except queue.Empty:
                break
            take = self._open
            if reply[0] == "error" and take is not None and reply[1] == take.ident:
                take.failure = reply[2]
            else:
                out.append(reply)
        return out

    def close(self, timeout: float = 30.0) -> list[tuple]:
        """Let pending saves finish, stop the process, release the ring; returns the last replies."""
        self.requests.put(None)
        self.process.join(timeout)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(2.0)
        replies = self.poll()
        self.ring.close()
        self.ring.shm.unlink()
        return replies
