"""A recording as the read-only leader of motion copying and ReTouch.

The recorded leader answers :meth:`RecordedLeader.read` with the recording's row for this tick:
the follower's command values of that recording (θ_cmd, θ̇_cmd, τ_cmd), which for a bilateral take
are the leader's own responses and for a retouched recording the edited motion. Velocity and
reaction torque are set, so the controllers use them as they are (no observer). ``apply``
ignores the torque and moves to the next row; after the last row the last row repeats and
:attr:`RecordedLeader.finished` is True.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.edits.speed_up import speed_up
from retouch_console.backend.plants.base import Plant
from retouch_console.errors import RecordingError


class RecordedLeader(Plant):
    """angle [rad], velocity [rad/s], reaction_torque [N·m]: (N, n_joints) rows, one per tick of
    ``period`` [s]. Rows are copied and made read-only."""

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
        self.angle, self.velocity, self.reaction_torque = arrays
        self.n_joints = shape[1]
        self.period = float(period)
        self.index = 0

    @classmethod
    def from_recording(cls, recording, speed: float = 1.0) -> RecordedLeader:
        """The leader of a store ``Recording`` (its command track), sped up by ``speed`` (k >= 1)."""
        command = recording.command
        angle, velocity, torque = command.angle, command.velocity, command.torque
        if speed != 1.0:
            angle = speed_up(angle, speed, velocity=False)
            velocity = speed_up(velocity, speed, velocity=True)
            torque = speed_up(torque, speed, velocity=False)
        return cls(angle, velocity, torque, 1.0 / recording.rate)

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
