"""The runtime's published state: a typed snapshot, and the shared-memory board that carries it.

The loop writes the board once per tick; a reader (the console, another process) copies it out
at any time without ever making the loop wait, and without waiting for the loop either. The
writer fills a private staging copy, then publishes it into one of two slots of shared memory
(the one readers are not directed to), each guarded by its own sequence counter (odd while
that slot is written), and finally points readers at it. A reader copies the slot it is pointed
at and retries only if that slot's counter was odd or changed meanwhile, i.e. if the writer
lapped it. A writer stalled in the middle of a publish (its process descheduled on a loaded
machine) therefore never holds readers up: they read the other, complete slot. Writes are plain
stores in order, which x86-64 keeps in order.

Layout: two uint64 counters and the uint64 index of the newest slot, then per slot a float64
region of named fields (shapes fixed by the robot: joint count, link count) and a JSON region
for text (mode, safety reason, messages, the loop's events, command replies), copied only when
it changed.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from enum import StrEnum
from multiprocessing import shared_memory

import numpy as np

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.events import LoopEvent, events_of

UNITS: tuple[str, ...] = ("leader", "follower", "editor")
HAND_UNITS: tuple[str, ...] = ("leader", "editor")
MAX_OBJECTS = 4
TEXT_BYTES = 16384
#: Slots the writer alternates between (two: one readers read, one it writes).
SLOTS = 2
_HEADER_BYTES = 8 * SLOTS + 8  # the slots' counters and the newest slot's index


class Phase(StrEnum):
    """A mode's phase; a ``str``, so the state's text and what prints it stay the same words."""

    NONE = ""  #: idle (no mode runs)
    #: Home's first phase: the grippers open where the arms are, so nothing held is dragged along
    RELEASE = "release"
    EASE_IN = "ease-in"  #: units ease into a recording's first pose (or home)
    RUN = "run"  #: the mode's motion runs
    #: Record until the leader is held: both arms hold still, no take is written yet
    WAIT_HAND = "waiting for the leader to be held"


@dataclass(frozen=True)
class UnitState:
    """One unit's latest values, (n_joints,) each: angle [rad], velocity [rad/s],
    reaction_torque τ_res [N·m] (observer estimate or recorded), torque_ref [N·m] (commanded)."""

    angle: np.ndarray
    velocity: np.ndarray
    reaction_torque: np.ndarray
    torque_ref: np.ndarray


@dataclass(frozen=True)
class CommandState:
    """The follower's command values θ_cmd [rad], θ̇_cmd [rad/s], τ_cmd [N·m], (n_joints,) each."""

    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class HandTarget:
    """A virtual hand's target: position [m] (3,), quaternion (w, x, y, z) or None, gripper 0..1 or None."""

    position: np.ndarray
    rotation: np.ndarray | None
    gripper: float | None


@dataclass(frozen=True)
class LoopStats:
    """Measured loop timing. Period error = |interval between tick starts − T| [ms].

    window_*: over the last ``window`` ticks; total_*: since the loop started (histogram with
    1 µs bins). misses: ticks that ended after the next tick's start time. compute: wall-clock
    time inside a tick [ms]; tick_cpu: the loop thread's own CPU time inside a tick [ms] (both
    since the loop started); wake_late: how late the sleep before a paced tick woke up [ms]
    (the loop spins the last 0.15 ms, so less than that costs nothing); after_tick_cpu: the CPU
    time [ms] per period of the thread that makes the tick's results and the take's row,
    publishes and steps the simulated arms (0 when the tick does it all).
    paced: real-time pacing
    (else as fast as possible); scheduler: "fifo" when the loop got a real-time priority, else
    "normal".
    """

    rate_hz: float
    period_error_p50_ms: float
    period_error_p99_ms: float
    period_error_max_ms: float
    total_p50_ms: float
    total_p99_ms: float
    total_max_ms: float
    misses: int
    compute_mean_ms: float
    compute_max_ms: float
    ticks: int
    paced: bool
    scheduler: str
    compute_p50_ms: float = 0.0
    compute_p99_ms: float = 0.0
    tick_cpu_p50_ms: float = 0.0
    tick_cpu_p99_ms: float = 0.0
    tick_cpu_max_ms: float = 0.0
    wake_late_p50_ms: float = 0.0
    wake_late_p99_ms: float = 0.0
    after_tick_cpu_p50_ms: float = 0.0
    after_tick_cpu_p99_ms: float = 0.0


@dataclass(frozen=True)
class SafetyState:
    """state: "ok", "stopping" (damping), "off" (torque off); reason of the last trip or None."""

    state: str
    reason: str | None


@dataclass(frozen=True)
class Reply:
    """The runtime's answer to a command: ok, a one-line message for people (the reason if
    refused), and the events the command made (a saved take, a mode started or ended, a
    safe stop), what a reader acts on."""

    id: int
    ok: bool
    message: str
    events: tuple[LoopEvent, ...] = ()


@dataclass(frozen=True)
class StateSnapshot:
    """Everything the console shows, at one tick.

    running: the loop is alive. mode: idle / record / play / retouch / home; phase
    (:class:`Phase`): "ease-in" while a unit eases into a recording's first pose, "run" while the
    mode's motion runs, "" when idle. time [s]: since the loop started; mode_time [s]: since the
    mode started. recording: the selected recording's name; recording_time /
    recording_duration [s]: position in it.
    units: present units' :class:`UnitState`. command: the follower's command values.
    link_names: the links in order; link_poses[unit] = (positions (n_links, 3) [m],
    quaternions (n_links, 4)) for every simulated unit, world frame. hands[unit]: the hand
    site's position [m]; hand_targets[unit]: the virtual hand's target or None. objects[name] =
    (position (3,), quaternion (4,)) of free bodies in the follower's scene (the tube).
    wall_time [s since the Unix epoch]: the loop's wall clock when it published this state, to
    measure how late a reader (the console, a browser on this machine) shows it. message: the
    loop's latest line, for people; events: its newest :class:`LoopEvent` (increasing numbers),
    what a reader acts on.
    """

    running: bool
    backend: str
    mode: Mode
    phase: Phase
    time: float
    mode_time: float
    recording: str | None
    recording_time: float
    recording_duration: float
    alpha: float
    speed: float
    units: dict[str, UnitState]
    command: CommandState
    link_names: tuple[str, ...]
    link_poses: dict[str, tuple[np.ndarray, np.ndarray]]
    hands: dict[str, np.ndarray]
    hand_targets: dict[str, HandTarget | None]
    objects: dict[str, tuple[np.ndarray, np.ndarray]]
    stats: LoopStats
    safety: SafetyState
    message: str | None
    last_saved: str | None
    replies: tuple[Reply, ...]
    wall_time: float = 0.0
    #: the last policy-led run's predictions (used, late); None before one ran
    policy_counts: tuple[int, int] | None = None
    events: tuple[LoopEvent, ...] = ()


def _reply(row) -> Reply:
    """A reply's JSON row: [id, ok, message, event rows]."""
    ident, ok, message, *rest = row
    return Reply(int(ident), bool(ok), str(message), events_of(rest[0] if rest else ()))


def _counts(value) -> tuple[int, int] | None:
    if isinstance(value, (list, tuple)) and len(value) == 2 and all(isinstance(v, int) for v in value):
        return int(value[0]), int(value[1])
    return None


def board_fields(n_joints: int, n_links: int) -> dict[str, tuple[int, ...]]:
    """Name -> shape of every float64 field of the board."""
    fields: dict[str, tuple[int, ...]] = {
        "scalars": (16,),
        "stats": (24,),
        "command": (3, n_joints),
        "objects_pos": (MAX_OBJECTS, 3),
        "objects_quat": (MAX_OBJECTS, 4),
    }
    for unit in UNITS:
        fields[f"{unit}/present"] = (2,)  # [unit present, links present]
        fields[f"{unit}/values"] = (4, n_joints)  # angle, velocity, reaction torque, torque_ref
        fields[f"{unit}/links_pos"] = (n_links, 3)
        fields[f"{unit}/links_quat"] = (n_links, 4)
        fields[f"{unit}/hand"] = (3,)
    for unit in HAND_UNITS:
        fields[f"{unit}/target"] = (9,)  # active, position 3, rotation 4 (nan = free), gripper
    return fields


# Indices into the "scalars" and "stats" fields.
SCALARS = (
    "time",
    "mode_time",
    "recording_time",
    "recording_duration",
    "alpha",
    "speed",
    "tick",
    "wall_time",
)
STATS = (
    "rate_hz",
    "p50",
    "p99",
    "max",
    "total_p50",
    "total_p99",
    "total_max",
    "misses",
    "compute_mean",
    "compute_max",
    "ticks",
    "paced",
    "fifo",
    "compute_p50",
    "compute_p99",
    "cpu_p50",
    "cpu_p99",
    "cpu_max",
    "wake_p50",
    "wake_p99",
    "after_tick_cpu_p50",
    "after_tick_cpu_p99",
)


class StateBoard:
    """A double-buffered, seqlocked block of shared memory. The door creates it; the loop's
    process attaches by name and writes it; readers attach by name."""

    def __init__(self, n_joints: int, n_links: int, name: str | None = None, create: bool = False) -> None:
        self.fields = board_fields(n_joints, n_links)
        self.n_joints, self.n_links = n_joints, n_links
        n_floats = sum(int(np.prod(s)) for s in self.fields.values())
        slot_bytes = 8 * n_floats + 8 + TEXT_BYTES  # floats, text length (padded to 8), text
        size = _HEADER_BYTES + SLOTS * slot_bytes
        self.shm = shared_memory.SharedMemory(name=name, create=create, size=size if create else 0)
        buf = self.shm.buf
        self._seq = np.ndarray((SLOTS,), np.uint64, buf, 0)
        self._newest = np.ndarray((1,), np.uint64, buf, 8 * SLOTS)
        self._slots = []
        for k in range(SLOTS):
            base = _HEADER_BYTES + k * slot_bytes
            self._slots.append(
                (
                    np.ndarray((n_floats,), np.float64, buf, base),
                    np.ndarray((1,), np.uint32, buf, base + 8 * n_floats),
                    np.ndarray((TEXT_BYTES,), np.uint8, buf, base + 8 * n_floats + 8),
                )
            )
        # The writer's staging copy: what it writes between begin() and end(), kept across
        # ticks so that fields it does not rewrite every tick stay as they were.
        self._staging = np.zeros(n_floats, np.float64)
        self._staged_text = b""
        self._text_version = 0
        self._slot_text_version = [0] * SLOTS
        self.views: dict[str, np.ndarray] = {}
        self._slices: dict[str, tuple[slice, tuple[int, ...]]] = {}
        offset = 0
        for key, shape in self.fields.items():
            count = int(np.prod(shape))
            self._slices[key] = (slice(offset, offset + count), shape)
            self.views[key] = self._staging[offset : offset + count].reshape(shape)
            offset += count
        if create:
            self._seq[:] = 0
            self._newest[0] = 0
            for floats, text_len, _ in self._slots:
                floats[:] = 0.0
                text_len[0] = 0

    @property
    def name(self) -> str:
        return self.shm.name

    # ------------------------------------------------------------------ writer side

    def begin(self) -> None:
        """Start a write into :attr:`views` (the writer's staging copy; readers see nothing yet)."""

    def end(self) -> None:
        """Publish what was written: into the slot readers are not pointed at, then point them at it."""
        k = (int(self._newest[0]) + 1) % SLOTS
        floats, text_len, text = self._slots[k]
        self._seq[k] += 1  # odd: slot k is being written
        floats[:] = self._staging
        if self._slot_text_version[k] != self._text_version:
            data = self._staged_text
            text[: len(data)] = np.frombuffer(data, np.uint8)
            text_len[0] = len(data)
            self._slot_text_version[k] = self._text_version
        self._seq[k] += 1
        self._newest[0] = k

    def write_text(self, payload: dict) -> None:
        """Replace the JSON region (call between :meth:`begin` and :meth:`end`)."""
        data = json.dumps(payload, separators=(",", ":")).encode()
        if len(data) > TEXT_BYTES:  # the events stay (readers act on them), their lines go
            events = [[*row[:5], ""] for row in payload.get("events", [])]
            short = {**payload, "replies": [], "events": events, "message": "(state text truncated)"}
            data = json.dumps(short, separators=(",", ":")).encode()[:TEXT_BYTES]
        self._staged_text = data
        self._text_version += 1

    # ------------------------------------------------------------------ reader side

    def read_raw(self, timeout: float = 2.0) -> tuple[dict[str, np.ndarray], dict]:
        """A consistent copy of the newest complete publish: (field name -> array, text dict).

        Never blocks the writer, and a writer stalled inside a publish does not block it either
        (it reads the other slot); it retries only while the writer laps it, and raises
        TimeoutError if that lasts ``timeout`` [s]."""
        deadline = time.monotonic() + timeout
        while True:
            k = int(self._newest[0])
            before = int(self._seq[k])
            if before % 2 == 0:
                floats_k, text_len, text_k = self._slots[k]
                floats = floats_k.copy()
                length = int(text_len[0])
                text = bytes(text_k[: min(length, TEXT_BYTES)])
                if int(self._seq[k]) == before:
                    break
            if time.monotonic() > deadline:
                raise TimeoutError("runtime state board stayed busy")
            time.sleep(0)
        arrays = {key: floats[s].reshape(shape) for key, (s, shape) in self._slices.items()}
        return arrays, (json.loads(text) if text else {})

    def close(self) -> None:
        # Views into the buffer must go before the mapping can close.
        self.views.clear()
        self._seq = self._newest = None  # type: ignore[assignment]
        self._slots = []
        self.shm.close()

    def unlink(self) -> None:
        self.shm.unlink()


def snapshot(arrays: dict[str, np.ndarray], text: dict, running: bool) -> StateSnapshot:
    """Build the typed :class:`StateSnapshot` from a board copy."""
    sc = dict(zip(SCALARS, arrays["scalars"]))
    st = dict(zip(STATS, arrays["stats"]))
    units, link_poses, hands = {}, {}, {}
    for unit in UNITS:
        present, links_present = arrays[f"{unit}/present"]
        if present:
            a, v, r, t = arrays[f"{unit}/values"]
            units[unit] = UnitState(a, v, r, t)
            hands[unit] = arrays[f"{unit}/hand"]
        if links_present:
            link_poses[unit] = (arrays[f"{unit}/links_pos"], arrays[f"{unit}/links_quat"])
    targets: dict[str, HandTarget | None] = {}
    for unit in HAND_UNITS:
        row = arrays[f"{unit}/target"]
        if row[0]:
            rotation = None if np.isnan(row[4]) else row[4:8]
            gripper = None if np.isnan(row[8]) else float(row[8])
            targets[unit] = HandTarget(row[1:4], rotation, gripper)
        else:
            targets[unit] = None
    names = text.get("objects", [])
    objects = {n: (arrays["objects_pos"][i], arrays["objects_quat"][i]) for i, n in enumerate(names)}
    command = arrays["command"]
    return StateSnapshot(
        running=running,
        backend=text.get("backend", "simulation"),
        mode=Mode(text.get("mode", Mode.IDLE)),
        phase=Phase(text.get("phase", Phase.NONE)),
        time=float(sc["time"]),
        mode_time=float(sc["mode_time"]),
        recording=text.get("recording"),
        recording_time=float(sc["recording_time"]),
        recording_duration=float(sc["recording_duration"]),
        alpha=float(sc["alpha"]),
        speed=float(sc["speed"]),
        units=units,
        command=CommandState(command[0], command[1], command[2]),
        link_names=tuple(text.get("link_names", ())),
        link_poses=link_poses,
        hands=hands,
        hand_targets=targets,
        objects=objects,
        stats=LoopStats(
            rate_hz=float(st["rate_hz"]),
            period_error_p50_ms=float(st["p50"]),
            period_error_p99_ms=float(st["p99"]),
            period_error_max_ms=float(st["max"]),
            total_p50_ms=float(st["total_p50"]),
            total_p99_ms=float(st["total_p99"]),
            total_max_ms=float(st["total_max"]),
            misses=int(st["misses"]),
            compute_mean_ms=float(st["compute_mean"]),
            compute_max_ms=float(st["compute_max"]),
            ticks=int(st["ticks"]),
            paced=bool(st["paced"]),
            scheduler="fifo" if st["fifo"] else "normal",
            compute_p50_ms=float(st["compute_p50"]),
            compute_p99_ms=float(st["compute_p99"]),
            tick_cpu_p50_ms=float(st["cpu_p50"]),
            tick_cpu_p99_ms=float(st["cpu_p99"]),
            tick_cpu_max_ms=float(st["cpu_max"]),
            wake_late_p50_ms=float(st["wake_p50"]),
            wake_late_p99_ms=float(st["wake_p99"]),
            after_tick_cpu_p50_ms=float(st["after_tick_cpu_p50"]),
            after_tick_cpu_p99_ms=float(st["after_tick_cpu_p99"]),
        ),
        safety=SafetyState(text.get("safety", "ok"), text.get("reason")),
        message=text.get("message"),
        last_saved=text.get("last_saved"),
        policy_counts=_counts(text.get("policy_counts")),
        replies=tuple(_reply(row) for row in text.get("replies", [])),
        events=events_of(text.get("events")),
        wall_time=float(sc["wall_time"]),
    )
