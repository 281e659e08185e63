"""Cameras beside the control loop: the loop asks for frames, a camera process draws them.

The loop's only part is to publish. At each camera instant (every 1/rate s of the loop's clock;
a take's first frame at its first tick) it copies its time, the take's time and the scene's
``qpos`` into a small ring in shared memory (:class:`FrameRing`, a few µs, :class:`CameraFeed`).
The camera process (:mod:`.camera_process`) takes the requests in order (:class:`FrameConsumer`),
draws every camera of its :class:`Source` (the simulation's offscreen renderer, or USB cameras),
writes the take's frames to its camera file and the latest frame of each camera to a
:class:`FrameBoard` the console reads. A paced loop never waits: a request that finds the ring
full is dropped and counted (the camera was too slow for that frame). An unpaced run (headless
commands) has no deadline, so it waits for room instead and loses no frame.

Takes: the ring's header names the take begun, the take ended and the take discarded; the
consumer opens a camera file per take (``path_of(take)``) at its first request, or when it
learns of the take without one (all its frames dropped), and closes it once the take has ended
and its last request is drawn, so every take the camera process knew of leaves a finished file.
A camera that fails stops drawing (the file keeps the frames so far; the reason goes to the
loop as one line) and the process goes on opening and closing take files, empty, so that no
take waits for cameras that will not come.
"""

from __future__ import annotations

import math
import os
import queue
import threading
import time as _time
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing import shared_memory
from pathlib import Path
from typing import Protocol

import numpy as np

from retouch_console.errors import ConfigError

#: Requests the ring holds: how far the camera process may fall behind before frames drop.
RING_SLOTS = 8
# Header of the ring (float64 slots): counters, then the take protocol and the consumer's state.
_WRITTEN, _READ, _DROPPED, _BEGUN, _ENDED, _DISCARDED, _STATUS, _TAKE_DROPPED, _DRAWN = range(9)
_HEADER = 10
# A request: [loop time, take id (0: none), take time, wall-clock time of the instant, qpos ...].
_TIME, _TAKE, _TAKE_TIME, _WALL, _QPOS = range(5)
#: The camera process's state as the ring shows it.
STARTING, RUNNING, FAILED = 0.0, 1.0, 2.0
#: An unpaced run waits at most this long [s] for a camera process that takes no request.
STALL_SECONDS = 300.0
#: Outside a take, a frame is asked for only once the scene moved by this much (largest change of
#: a qpos entry, rad or m) since the last one: at the wrist camera's 0.3 m from the shoulder,
#: 1 mrad is 0.3 mm, under a pixel of a 320×240 image; a console at rest renders nothing.
STILL = 1e-3
#: A live frame (outside a take) is asked for only while the ring is less full than this: the
#: rest of the ring is kept for a take's frames, so a take's first frame never waits behind
#: live ones (a paced loop would drop it, and the take's first frame would come after t = 0).
LIVE_SLOTS = RING_SLOTS // 2


@dataclass(frozen=True)
class CameraChoice:
    """Which cameras a run records: ``names`` of the robot's simulated cameras (None: all of
    them) and ``devices``, (name, device) pairs of USB cameras (device: an index such as "0" or
    a path). A device named like a simulated camera takes its place."""

    names: tuple[str, ...] | None = None
    devices: tuple[tuple[str, str], ...] = ()


class Source(Protocol):
    """What draws the cameras: every camera's (H, W, 3) uint8 RGB image of the scene at ``qpos``
    (a USB camera ignores it and gives its next frame). Made in the thread that draws."""

    names: tuple[str, ...]

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]: ...

    def close(self) -> None: ...


class Sources:
    """Several sources as one (the simulation's cameras and USB cameras); names in order."""

    def __init__(self, sources: list[Source]) -> None:
        self.sources = sources
        self.names = tuple(n for s in sources for n in s.names)

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        out: dict[str, np.ndarray] = {}
        for source in self.sources:
            out.update(source.render(qpos))
        return out

    def close(self) -> None:
        for source in self.sources:
            source.close()


def next_frame(now: float, due: float, period: float) -> tuple[bool, int, float]:
    """The camera schedule at time ``now`` [s] with the next frame due at ``due`` [s]:
    (take a frame now?, instants skipped, when the next one is due). Frames are due every
    ``period`` [s]; instants that passed between two looks are skipped, not taken in a burst."""
    if now < due - 1e-9:
        return False, 0, due
    missed = int(math.floor((now - due) / period + 1e-9))
    return True, missed, due + (missed + 1) * period


class FrameRing:
    """The loop's frame requests and the take protocol, in a float64 array shared with the camera
    process (``shared``: a ``RawArray("d", FrameRing.size(nq))``). Single producer (the loop),
    single consumer (the camera process)."""

    def __init__(self, shared, nq: int) -> None:
        self.nq = nq
        self.view = np.frombuffer(shared, dtype=np.float64)
        self.header = self.view[:_HEADER]
        self.slots = self.view[_HEADER:].reshape(RING_SLOTS, _QPOS + nq)

    @staticmethod
    def size(nq: int) -> int:
        return _HEADER + RING_SLOTS * (_QPOS + nq)

    # producer side
    def full(self) -> bool:
        return self.header[_WRITTEN] - self.header[_READ] >= RING_SLOTS

    def pending(self) -> int:
        """Requests written and not yet taken."""
        return int(self.header[_WRITTEN]) - int(self.header[_READ])

    def push(
        self, time: float, take: int, take_time: float, qpos: np.ndarray, wall: float | None = None
    ) -> bool:
        """Append a request (``wall``: the instant's wall-clock time [s since the epoch], now
        when None); False (and counted as dropped) when the ring is full."""
        header = self.header
        written = int(header[_WRITTEN])
        if written - int(header[_READ]) >= RING_SLOTS:
            header[_DROPPED] += 1
            return False
        slot = self.slots[written % RING_SLOTS]
        slot[_TIME], slot[_TAKE], slot[_TAKE_TIME] = time, take, take_time
        slot[_WALL] = _time.time() if wall is None else wall
        if self.nq:  # USB cameras alone draw no scene: no state to pass
            slot[_QPOS:] = qpos
        header[_WRITTEN] = written + 1  # only now the consumer may take it
        return True

    # consumer side
    def pop(self) -> np.ndarray | None:
        """The oldest request (a copy), or None."""
        read = int(self.header[_READ])
        if int(self.header[_WRITTEN]) == read:
            return None
        out = self.slots[read % RING_SLOTS].copy()
        self.header[_READ] = read + 1
        return out

    @property
    def status(self) -> float:
        return float(self.header[_STATUS])

    @property
    def dropped(self) -> int:
        return int(self.header[_DROPPED])

    @property
    def drawn(self) -> int:
        """Requests the camera process has drawn (every camera of one instant is one)."""
        return int(self.header[_DRAWN])


class CameraFeed:
    """The loop's side of the cameras: asks for a frame at each camera instant, names the takes.

    ring: the shared ring; rate [Hz]: frames per second; paced: the loop keeps real time (a full
    ring drops the frame) or not (it waits for room); path_of(take): the camera file of take
    ``take`` (1, 2, …); alive(): the camera process still runs; errors: where the camera
    process puts its one-line reasons. All calls are cheap enough for every tick: between two
    camera instants :meth:`tick` compares two numbers.
    """

    def __init__(
        self,
        ring: FrameRing,
        rate: float,
        paced: bool,
        path_of: Callable[[int], Path],
        alive: Callable[[], bool],
        errors,
    ) -> None:
        if not rate > 0:
            raise ConfigError(f"camera rate must be positive, not {rate}")
        self.ring, self.period, self.paced = ring, 1.0 / rate, paced
        self.path_of, self.alive, self.errors = path_of, alive, errors
        self.due = 0.0
        self.take = 0  # the take running (0: none)
        self.takes = 0  # takes begun so far
        self._dropped_at_begin = 0
        self._asked_why = 0  # camera instants the failure's reason has been looked for
        self.failed: str | None = None  # the reason the cameras stopped, once known
        self._last_qpos: np.ndarray | None = None  # the scene of the last frame asked for

    @property
    def running(self) -> bool:
        """The cameras draw (or are starting): neither failed nor gone."""
        return self.failed is None and self.ring.status != FAILED

    def begin_take(self, time: float, qpos: np.ndarray) -> Path | None:
        """A take starts at loop time ``time`` [s] with the scene at ``qpos``: its first frame
        now, its file's path returned (None when the cameras have failed: no file will come)."""
        if not self.running:
            return None
        self.takes += 1
        self.take = self.takes
        self._dropped_at_begin = self.ring.dropped
        self.ring.header[_BEGUN] = self.take
        self._push(time, 0.0, qpos)
        self.due = time + self.period
        return self.path_of(self.take)

    def end_take(self, discard: bool = False) -> None:
        """The take ends (its last frame was asked for); ``discard``: its file is not wanted."""
        if self.take == 0:
            return
        header = self.ring.header
        header[_TAKE_DROPPED] = self.ring.dropped - self._dropped_at_begin
        if discard:
            header[_DISCARDED] = self.take
        header[_ENDED] = self.take  # last: the consumer may close the file from now on
        self.take = 0

    def is_due(self, time: float) -> bool:
        """A frame is due at loop time ``time`` [s] (the scene's state is read only then)."""
        return time >= self.due - 1e-9

    def tick(self, time: float, take_time: float, qpos: np.ndarray) -> str | None:
        """After a tick: the loop at ``time`` [s], the take at ``take_time`` [s] (ignored without
        a take), the scene at ``qpos``. Returns the cameras' one-line failure once, else None."""
        if not self.is_due(time):
            return None
        _, _, self.due = next_frame(time, self.due, self.period)
        if self.failed is not None:
            return None
        if self.ring.status == FAILED:
            return self._fail()
        if not self.take and self._still(qpos):
            return None  # a live view of a scene at rest: the frame shown is still true
        if not self.take and self.ring.pending() >= LIVE_SLOTS:
            return None  # the camera process is behind: a live frame would only be old when drawn
        self._push(time, take_time if self.take else 0.0, qpos)
        if self.failed is not None:  # an unpaced wait gave up
            return self.failed
        return self._fail() if self.ring.status == FAILED else None

    def _still(self, qpos: np.ndarray) -> bool:
        """The scene has not moved (by :data:`STILL`) since the last frame asked for."""
        last = self._last_qpos
        return last is not None and float(np.max(np.abs(qpos - last))) < STILL

    def _push(self, time: float, take_time: float, qpos: np.ndarray) -> None:
        self._last_qpos = qpos.copy()
        ring = self.ring
        if not self.paced and ring.full():  # no deadline to keep: wait for the camera process
            progress, since = ring.drawn, _time.monotonic()
            while ring.full() and ring.status != FAILED and self.alive():
                if ring.drawn != progress:
                    progress, since = ring.drawn, _time.monotonic()
                elif _time.monotonic() - since > STALL_SECONDS:
                    self.failed = f"cameras stopped: the camera process took no frame in {STALL_SECONDS:g} s"
                    return
                _time.sleep(0.0005)
            if not self.alive() and ring.status != FAILED:
                self.failed = "cameras stopped: the camera process ended"
                return
        ring.push(time, self.take, take_time, qpos)

    def _fail(self) -> str | None:
        """The failure's one line, once it has arrived (a paced loop never waits for it: it looks
        again at the next camera instants, for about a second)."""
        try:
            reason = self.errors.get_nowait() if self.paced else self.errors.get(timeout=1.0)
        except (queue.Empty, OSError, ValueError):
            self._asked_why += 1
            if self.paced and self._asked_why < 30:
                return None
            reason = "cameras stopped (no reason given)"
        self.failed = reason
        return reason


#: Bytes before a camera's pixels on the board: its sequence counter and three time stamps.
_BOARD_STAMPS = 32


@dataclass(frozen=True)
class LiveFrame:
    """A camera's latest frame on the board: loop_time [s] (the loop's clock, as the state's
    time), take_time [s] on the recording's clock (None: drawn outside a take), wall_time [s
    since the epoch] of the instant it shows, and the image (H, W, 3) uint8."""

    loop_time: float
    take_time: float | None
    wall_time: float
    image: np.ndarray

    def age(self, now: float | None = None) -> float:
        """How old the instant shown is [s] at wall-clock time ``now`` (default: now)."""
        return (_time.time() if now is None else now) - self.wall_time


class FrameBoard:
    """The latest frame of each camera in named shared memory, each behind its own sequence counter
    (odd while written): the camera process writes, any process reads without making it wait.

    Layout: [state uint64 (1 once the cameras failed), padding], then per camera [sequence
    uint64, loop time float64 [s], take time float64 [s] (NaN outside a take), wall-clock time
    float64 [s since the epoch] of the instant shown, H·W·3 uint8, padding to 8 bytes].
    ``create``: make the block (its creator unlinks it); else attach to ``name``.
    """

    def __init__(
        self,
        names: tuple[str, ...],
        shape: tuple[int, int, int],
        name: str | None = None,
        create: bool = False,
    ) -> None:
        self.names, self.shape = tuple(names), tuple(shape)
        pixels = int(np.prod(shape))
        self._stride = _BOARD_STAMPS + (pixels + 7) // 8 * 8
        size = 16 + self._stride * len(self.names)
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=size if create else 0)
        buf = self.shm.buf
        self._state = np.ndarray((1,), np.uint64, buf, 0)
        self._cams = {}
        for k, cam in enumerate(self.names):
            base = 16 + k * self._stride
            self._cams[cam] = (
                np.ndarray((1,), np.uint64, buf, base),
                np.ndarray((3,), np.float64, buf, base + 8),  # loop, take and wall time
                np.ndarray(self.shape, np.uint8, buf, base + _BOARD_STAMPS),
            )
        if create:
            self._state[0] = 0
            for seq, stamp, _ in self._cams.values():
                seq[0], stamp[:] = 0, math.nan

    @property
    def name(self) -> str:
        return self.shm.name

    @property
    def failed(self) -> bool:
        """The cameras have stopped (no new frame will come)."""
        return bool(self._state[0])

    def set_failed(self) -> None:
        self._state[0] = 1

    def write(
        self, cam: str, time: float, image: np.ndarray, take_time: float = math.nan, wall: float = math.nan
    ) -> None:
        """Camera ``cam``'s newest frame, of the instant at loop time ``time`` [s], take time
        ``take_time`` [s] (NaN: no take) and wall-clock time ``wall`` [s since the epoch]."""
        seq, stamp, pixels = self._cams[cam]
        seq[0] += 1
        stamp[:] = (time, take_time, wall)
        pixels[...] = image
        seq[0] += 1

    def read(self, cam: str, timeout: float = 0.5) -> tuple[float, np.ndarray] | None:
        """(loop time [s], a copy of the image) of camera ``cam``'s latest frame; None before
        the first. :meth:`read_frame` also gives its take and wall-clock time."""
        frame = self.read_frame(cam, timeout)
        return None if frame is None else (frame.loop_time, frame.image)

    def read_frame(self, cam: str, timeout: float = 0.5) -> LiveFrame | None:
        """Camera ``cam``'s latest frame with its stamps (:class:`LiveFrame`); None before the first."""
        seq, stamp, pixels = self._cams[cam]
        deadline = _time.monotonic() + timeout
        while True:
            before = int(seq[0])
            if before % 2 == 0:
                if before == 0:
                    return None
                stamps, image = stamp.copy(), pixels.copy()
                if int(seq[0]) == before:
                    take = float(stamps[1])
                    return LiveFrame(
                        float(stamps[0]), None if math.isnan(take) else take, float(stamps[2]), image
                    )
            if _time.monotonic() > deadline:
                return None
            _time.sleep(0)

    def close(self) -> None:
        self._cams = {}
        self._state = None
        self.shm.close()

    def unlink(self) -> None:
        self.shm.unlink()


class FrameConsumer:
    """The camera process's loop: draw each request, write take files and the board.

    open_source(): makes the :class:`Source` (in the drawing thread); open_file(path, names):
    a camera file with ``append(time, images)`` and ``close(dropped, keep)``; board: the latest
    frames (or None); errors: a queue for one-line reasons; stop: an event that ends the loop.
    """

    def __init__(
        self,
        ring: FrameRing,
        open_source: Callable[[], Source],
        open_file: Callable[[Path, tuple[str, ...]], object],
        path_of: Callable[[int], Path],
        names: tuple[str, ...],
        board: FrameBoard | None,
        errors,
        stop: threading.Event,
    ) -> None:
        self.ring, self.open_source, self.open_file, self.path_of = ring, open_source, open_file, path_of
        self.names, self.board, self.errors, self.stop = names, board, errors, stop
        self.opened = 0  # the last take whose file was opened
        self.file = None
        self.source: Source | None = None

    def run(self) -> None:
        try:
            self.source = self.open_source()
            self.ring.header[_STATUS] = RUNNING
        except Exception as exc:  # no OpenGL, no device: one line; takes go on without cameras
            self._failed(f"cameras off: {exc}")
        try:
            while not self.stop.is_set():
                if not self.step():
                    self.stop.wait(0.002)
            while self.step():  # what was asked for before the stop
                pass
        finally:
            self._close_file()
            if self.source is not None:
                self.source.close()

    def step(self) -> bool:
        """Handle the take protocol and draw one request; False when there was none."""
        header = self.ring.header
        ended, begun = int(header[_ENDED]), int(header[_BEGUN])  # before the pop: see the module's note
        request = self.ring.pop()
        take = 0 if request is None else int(request[_TAKE])
        if self.file is not None and self.opened <= ended and (request is None or take != self.opened):
            self._close_file()
        if request is not None and take > self.opened:
            self._open(take)
        elif request is None and begun > self.opened:
            self._open(begun)
        if request is None:
            return False
        if take == 0 and self.ring.pending() > 0:
            return True  # a live frame with a newer request behind it: drawing it would show the past
        if self.source is not None:
            try:
                images = self.source.render(request[_QPOS:])
            except Exception as exc:  # a camera failing must not end the take: its frames so far stay
                self._failed(f"cameras stopped: {type(exc).__name__}: {exc}")
                self._close_file()
                return True
            if self.file is not None and take == self.opened:
                self.file.append(float(request[_TAKE_TIME]), images)
            if self.board is not None:
                take_time = float(request[_TAKE_TIME]) if take else math.nan
                for cam in self.names:
                    self.board.write(
                        cam, float(request[_TIME]), images[cam], take_time, float(request[_WALL])
                    )
            header[_DRAWN] += 1
        return True

    def _open(self, take: int) -> None:
        self._close_file()
        self.opened = take
        try:
            self.file = self.open_file(self.path_of(take), self.names)
        except Exception as exc:
            self._failed(f"cameras off: {exc}")

    def _close_file(self) -> None:
        if self.file is None:
            return
        header = self.ring.header
        keep = int(header[_DISCARDED]) != self.opened
        dropped = int(header[_TAKE_DROPPED]) if int(header[_ENDED]) >= self.opened else 0
        file, self.file = self.file, None
        try:
            file.close(dropped, keep)
        except Exception as exc:
            self._failed(f"cameras: the take's camera file could not be finished ({exc})")

    def _failed(self, reason: str) -> None:
        if self.source is not None:
            try:
                self.source.close()
            except Exception:
                pass
            self.source = None
        if self.ring.header[_STATUS] != FAILED:
            self.errors.put(reason)
            self.ring.header[_STATUS] = FAILED
            if self.board is not None:
                self.board.set_failed()


def resolve_choice(setup, choice: CameraChoice, simulated_follower: bool):
    """The simulated cameras (a ``CameraSetup``) and USB devices ((name, device), …) a run records.

    Unknown names, repeated names and simulated cameras without a simulated follower are one
    line each (raised before any work).
    """
    device_names = [n for n, _ in choice.devices]
    if len(set(device_names)) != len(device_names) or not all(n.isidentifier() for n in device_names):
        raise ConfigError("--camera names must be distinct identifiers (NAME=DEVICE)")
    wanted = setup.choose(None if choice.names is None else list(choice.names))
    sim = wanted.choose([n for n in wanted.names if n not in device_names])
    if sim.cameras and not simulated_follower:
        raise ConfigError(
            f"the follower is a real arm: simulated cameras ({', '.join(sim.names)}) need the simulated"
            " follower; give USB cameras with --camera NAME=DEVICE"
        )
    return sim, tuple(choice.devices)


def camera_file_prefix() -> str:
    """A prefix no other run's camera files have (this process and a random part)."""
    return f"cameras-{os.getpid()}-{os.urandom(3).hex()}"
