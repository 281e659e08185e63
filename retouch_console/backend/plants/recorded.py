"""A recording as the read-only leader of motion copying and ReTouch.

The recorded leader answers :meth:`RecordedLeader.read` with the recording's row for this tick:
the follower's command values of that recording (θ_cmd, θ̇_cmd, τ_cmd), which for a bilateral take
are the leader's own responses and for a retouched recording the edited motion. Velocity and
reaction torque are set, so the controllers use them as they are (no observer). ``apply``
ignores the torque and moves to the next row; after the last row the last row repeats and
:attr:`RecordedLeader.finished` is True.

What it replays is a :class:`Track`, the one way a recording reaches the engine: made (and
checked, once) by :func:`track_of` from a store ``Recording``, in memory, or mapped by the loop's
process from the shared block the console's process made of a checked track
(``runtime/tracks.py``). A leader at ×1 reads the track's rows as they are (views, no copy).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.edits.speed_up import speed_up
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import RecordingError


@dataclass(frozen=True, eq=False)
class Track:
    """A recording's command rows as a leader replays them: angle θ_cmd [rad], velocity θ̇_cmd
    [rad/s] and torque τ_cmd [N·m], (N, n_joints) float64 each, read-only; ``rate`` [Hz] the
    rows were taken at; ``speed_factor``: the recording's own (its lineage); ``follower``: its
    follower's angle [rad] (N, n_joints), which a segment edit fades from and back to, or None
    (a shared track carries the command only).

    Made by :func:`track_of`, which checks it, or mapped from a shared block of a checked one
    (``runtime.tracks.open_track``): a Track is never checked again where it is read.
    """

    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray
    rate: float
    speed_factor: float = 1.0
    follower: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.angle.shape[0])

    @property
    def n_joints(self) -> int:
        return int(self.angle.shape[1])

    @property
    def period(self) -> float:
        """Tick period of the rows [s]."""
        return 1.0 / self.rate

    @property
    def duration(self) -> float:
        """Length [s]: rows × period, so a one-row track lasts one tick."""
        return self.n_samples / self.rate


def read_only(values) -> np.ndarray:
    """``values`` as float64, not copied when it is float64 already; a view of its own, so making
    it read-only leaves the caller's array writeable."""
    view = np.asarray(values, dtype=np.float64).view()
    view.flags.writeable = False
    return view


def track_of(recording, name: str | None = None) -> Track:
    """The checked track of a store ``Recording`` (its command rows, not copied); a Track as it is.

    The one check of what a leader replays, made where the track is made: three (N, n_joints)
    arrays of one shape, N >= 1, every value finite, a rate [Hz] and a speed factor > 0. Raises
    :class:`RecordingError` with one line naming ``name`` and the problem.
    """
    if isinstance(recording, Track):
        return recording
    what = f"recording '{name}'" if name else "the recording"
    command = recording.command
    arrays = [read_only(a) for a in (command.angle, command.velocity, command.torque)]
    shape = arrays[0].shape
    if len(shape) != 2 or shape[0] == 0 or any(a.shape != shape for a in arrays):
        shapes = ", ".join(str(a.shape) for a in arrays)
        raise RecordingError(f"{what}: its command rows need one shape (N >= 1, joints), not {shapes}")
    for signal, values in zip(("angle", "velocity", "torque"), arrays):
        finite = np.isfinite(values)
        if not finite.all():
            row, joint = np.argwhere(~finite)[0]
            raise RecordingError(f"{what}: its command {signal} is not finite at row {row}, joint {joint}")
    rate, factor = float(recording.rate), float(recording.meta.speed_factor)
    if not (math.isfinite(rate) and rate > 0 and math.isfinite(factor) and factor > 0):
        raise RecordingError(f"{what}: its rate ({rate:g} Hz) and speed factor ({factor:g}) must be > 0")
    follower = (getattr(recording, "units", None) or {}).get("follower")
    follower_angle = None
    if follower is not None and np.shape(follower.angle) == shape:
        follower_angle = read_only(follower.angle)
    return Track(*arrays, rate=rate, speed_factor=factor, follower=follower_angle)


class RecordedLeader(Plant):
    """angle [rad], velocity [rad/s], reaction_torque [N·m]: (N, n_joints) rows, one per tick of
    ``period`` [s]. Rows given here are checked, copied and made read-only; a track's are read
    as they are (:meth:`from_track`)."""

    def __init__(
        self, angle: np.ndarray, velocity: np.ndarray, reaction_torque: np.ndarray, period: float
    ) -> None:
        arrays = [np.array(a, dtype=float) for a in (angle, velocity, reaction_torque)]
        shape = arrays[0].shape
        if len(shape) != 2 or shape[0] == 0 or any(a.shape != shape for a in arrays):
            raise RecordingError(
                "a recorded leader needs angle, velocity and torque rows of one shape (N, joints)"
            )
        if not all(np.all(np.isfinite(a)) for a in arrays):
            raise RecordingError("a recorded leader's rows must be finite")
        if not period > 0:
            raise RecordingError("a recorded leader needs a period > 0")
        for a in arrays:
            a.flags.writeable = False
        self._take(*arrays, period)

    def _take(
        self, angle: np.ndarray, velocity: np.ndarray, reaction_torque: np.ndarray, period: float
    ) -> None:
        self.angle, self.velocity, self.reaction_torque = angle, velocity, reaction_torque
        self.n_joints = int(angle.shape[1])
        self.period = float(period)
        self.index = 0

    @classmethod
    def from_track(cls, track: Track, speed: float = 1.0) -> RecordedLeader:
        """The leader of a checked ``track``, sped up by ``speed`` (k > 0).

        At ×1 its rows are the track's own arrays (views: nothing is copied or scanned when a
        run starts in the loop's process); another speed makes new rows of the checked ones.
        """
        angle, velocity, torque = track.angle, track.velocity, track.torque
        if speed != 1.0:
            angle = read_only(speed_up(angle, speed, velocity=False))
            velocity = read_only(speed_up(velocity, speed, velocity=True))
            torque = read_only(speed_up(torque, speed, velocity=False))
        leader = cls.__new__(cls)
        leader._take(angle, velocity, torque, track.period)
        return leader
    @property
    def n_samples(self) -> int:
        return int(self.angle.shape[0])

    @property
    def duration(self) -> float:
        """Length [s]: rows × period."""
        return self.n_samples * self.period

    @property
    def time(self) -> float:
        """Time of the current row [s]."""
        return self.index * self.period

    @property
    def finished(self) -> bool:
        """True once every row has been played."""
        return self.index >= self.n_samples

    def row(self, index: int) -> UnitReading:
        """Row ``index`` (clamped to the recording) as a reading."""
        i = min(max(index, 0), self.n_samples - 1)
        return UnitReading(
            angle=self.angle[i], velocity=self.velocity[i], reaction_torque=self.reaction_torque[i]
        )

    def read(self) -> UnitReading:
        """The current row (the last one once finished)."""
        return self.row(self.index)

    def apply(self, torque_ref: np.ndarray) -> None:
        """Ignore the torque (nothing moves a recording) and advance one row."""
        self.index += 1

    def rewind(self) -> None:
        """Back to the first row."""
        self.index = 0
