"""A recording in memory: the time vector, every unit's four signals, the command values, metadata.

All arrays are float64. ``time`` has shape (N,) [s]; every track array has shape (N, n_joints)
in the order of ``joint_names``. Angles [rad], velocities [rad/s], torques [N·m].
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from retouch_console import __version__

#: Units a recording may hold, in the order they are stored and shown.
UNITS = ("leader", "follower", "editor")
#: Signals of one unit, as stored under ``/units/<unit>/``.
UNIT_SIGNALS = ("angle", "velocity", "reaction_torque", "torque_ref")
#: The follower's command values, as stored under ``/command/``.
COMMAND_SIGNALS = ("angle", "velocity", "torque")
#: How a recording came to be.
OPERATIONS = ("recorded", "copied", "sped-up", "retouched", "re-timed", "imported", "policy-run")
#: A curator's verdict on a recording (the file's ``quality`` attribute; absent = unlabelled).
QUALITIES = ("accepted", "rejected", "unlabelled")


def now_iso() -> str:
    """The current UTC time as ISO 8601 with seconds, e.g. ``2025-05-01T12:00:00+00:00``."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat()


@dataclass(frozen=True, eq=False)
class UnitTrack:
    """One unit over a recording: angle [rad], velocity [rad/s], estimated reaction torque τ_res
    [N·m] and torque reference τ_ref [N·m], each (N, n_joints). A unit that is itself a recording
    (the leader in ReTouch) has no motor: its torque_ref is stored as zeros."""

    angle: np.ndarray
    velocity: np.ndarray
    reaction_torque: np.ndarray
    torque_ref: np.ndarray

    def signals(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in UNIT_SIGNALS}


@dataclass(frozen=True, eq=False)
class CommandTrack:
    """The follower's command values θ_cmd [rad], θ̇_cmd [rad/s], τ_cmd [N·m], each (N, n_joints).
    Motion copying this recording makes the follower track θ_cmd and drive τ_f → −τ_cmd."""

    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray

    def signals(self) -> dict[str, np.ndarray]:
        return {name: getattr(self, name) for name in COMMAND_SIGNALS}


@dataclass(frozen=True)
class RecordingMeta:
    """What a recording is and where it came from (its lineage).

    robot: robot name (``robot.toml``); backend: "simulation" or "hardware" (or "unknown" for an
    import); controller: the controller that ran (e.g. "bilateral", "retouch"); params: its
    parameters (gains, cutoffs [rad/s], period [s] ...), values float, int, str, bool or lists of
    floats; alpha: the ReTouch ratio when one was used; speed_factor: × relative to the first
    recording of the lineage; parent: the name of the recording this one was made from;
    operation: one of :data:`OPERATIONS`; created: ISO 8601 time; outcome: the task's result when
    known ("success" or the reason it failed; "safe stop: <reason>" for a take a safe stop cut
    short); incomplete: True when a take was cut short (a crash, a fault, a safe stop); name: the
    recording's name in its store (the file's stem, set on save and load); quality: one of
    :data:`QUALITIES` (a curator's label, editable: :mod:`.labels`), notes: free text, tags: short
    labels (editable too). For a ReTouch take
    alpha is the α at its start; the α of every tick is :attr:`Recording.alpha`.

    Lineage of an edit (absent, None, when not used): segment (t0, t1) [s] of the parent's time
    that a segment ReTouch edited; edit_speed: the speed it was replayed at, relative to the
    parent's timing; blend [s]: the α ramps' time; pre_roll, post_roll [s]: the context
    replayed around it; alpha_schedule: the schedule in words; speed_profile: a re-timing's
    profile ``"T0-T1:K,…"`` (parent seconds) and profile_border [s] its smooth borders;
    lineage: every earlier step of the chain as JSON text (a list of objects, oldest first;
    "[]" or None for an original), so a chain's history is readable from its last file alone.
    policy: the policy folder's name that led the take (a policy's run, a ReTouch of what a
    policy did; its parent is then None).
    """

    robot: str
    backend: str
    controller: str
    params: dict[str, Any] = field(default_factory=dict)
    alpha: float | None = None
    speed_factor: float = 1.0
    parent: str | None = None
    operation: str = "recorded"
    created: str = field(default_factory=now_iso)
    software_version: str = __version__
    outcome: str | None = None
    incomplete: bool = False
    name: str | None = None
    quality: str = "unlabelled"
    notes: str = ""
    tags: tuple[str, ...] = ()
    segment: tuple[float, float] | None = None
    edit_speed: float | None = None
    blend: float | None = None
    pre_roll: float | None = None
    post_roll: float | None = None
    alpha_schedule: str | None = None
    speed_profile: str | None = None
    profile_border: float | None = None
    lineage: str | None = None
    policy: str | None = None

    def __post_init__(self) -> None:
        if self.segment is not None and not isinstance(self.segment, tuple):
            try:  # a journal's JSON header gives a list
                object.__setattr__(self, "segment", tuple(float(v) for v in self.segment))
            except (TypeError, ValueError):
                pass  # check_meta reports it

    def step(self) -> dict[str, Any]:
        """This recording's own step of its lineage (what :attr:`lineage` of a child appends)."""
        keys = ("operation", "parent", "created", "controller", "speed_factor", "alpha", *LINEAGE_FIELDS)
        out: dict[str, Any] = {"name": self.name}
        for key in keys:
            value = getattr(self, key)
            if value is not None:
                out[key] = list(value) if isinstance(value, tuple) else value
        return out

    def history(self) -> list[dict[str, Any]]:
        """The lineage before this recording, oldest first ([] for an original or an old file)."""
        import json

        if not self.lineage:
            return []
        try:
            steps = json.loads(self.lineage)
        except ValueError:
            return []
        return steps if isinstance(steps, list) else []

    def child_lineage(self) -> str:
        """The ``lineage`` text of a recording made from this one: its history plus this step."""
        import json

        return json.dumps([*self.history(), self.step()])

    def with_(self, **changes: Any) -> RecordingMeta:
        """A copy with some fields changed."""
        return replace(self, **changes)


#: Optional per-tick scalar signals (N,), stored as ``/<name>`` when present (and journaled by
#: takes that record them): α, and the parent time each row came from.
SCALARS = ("alpha", "source_time")
#: Lineage fields of an edit (see :class:`RecordingMeta`).
LINEAGE_FIELDS = (
    "segment",
    "edit_speed",
    "blend",
    "pre_roll",
    "post_roll",
    "alpha_schedule",
    "policy",
    "speed_profile",
    "profile_border",
)


@dataclass(frozen=True, eq=False)
class Recording:
    """A whole recording. ``rate`` [Hz] is the control rate the rows were taken at.

    alpha: the ReTouch ratio α in effect at every tick (N,), or None (not a ReTouch take, or a
    file written before α was recorded per tick; ``meta.alpha`` is then the only value known).
    source_time: the parent time [s] each row came from (N,), monotone, or None (an original, or
    a file from before provenance). edited: the per-row intervention mask (N,) bool, true where
    the row is not the parent's own (an edit changed it), or None.
    """

    time: np.ndarray
    rate: float
    joint_names: tuple[str, ...]
    units: dict[str, UnitTrack]
    command: CommandTrack
    meta: RecordingMeta
    alpha: np.ndarray | None = None
    source_time: np.ndarray | None = None
    edited: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.time.shape[0])

    @property
    def duration(self) -> float:
        """Length [s]: samples × period, so a one-sample recording lasts one tick."""
        return self.n_samples / self.rate

    @property
    def follower(self) -> UnitTrack:
        return self.units["follower"]

    def with_meta(self, **changes: Any) -> Recording:
        return replace(self, meta=self.meta.with_(**changes))

    def arrays(self) -> dict[str, np.ndarray]:
        """Every array by its HDF5 path (``time``, ``units/<unit>/<signal>``, ``command/<signal>``)."""
        out = {"time": self.time}
        for unit in UNITS:
            if unit in self.units:
                for signal, values in self.units[unit].signals().items():
                    out[f"units/{unit}/{signal}"] = values
        for signal, values in self.command.signals().items():
            out[f"command/{signal}"] = values
        for name in SCALARS:
            if getattr(self, name) is not None:
                out[name] = getattr(self, name)
        if self.edited is not None:
            out["edited"] = self.edited
        return out

    @property
    def nbytes(self) -> int:
        """Bytes of array data held [B]."""
        return sum(a.nbytes for a in self.arrays().values())
