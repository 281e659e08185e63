"""The commands the runtime accepts (from the console or a script), as small frozen dataclasses.

A command is sent through :meth:`retouch_console.backend.runtime.Runtime.send`; the loop applies
it between two ticks, so a change (α, a hand target) takes effect at the next tick. A command
that cannot be done now (Play while recording, α outside [0, 1]) is refused as a whole with a
one-line reason (:class:`~retouch_console.errors.RefusedError` on the sender's side).

Modes:

- ``idle``: every unit holds its pose (the simulated arms stay where they are).
- ``record``: four-channel bilateral control of leader and follower; the take is written through
  the store and saved when the mode ends (``Stop``). Refused when the units' poses differ by
  more than [safety].start_pose_margin_deg.
- ``play``: motion copying of the selected recording (sped up by the current speed factor); the
  follower first eases into the recording's first pose ([safety].ease_in_seconds).
- ``retouch``: Motion ReTouch of the selected recording with the follower and the editor at the
  current α; follower and editor first ease into the first pose; the follower's command values
  are saved as a new recording whose parent is the edited one. After ``SetSegment`` only that
  segment is replayed (at its edit speed, α ramped in and out) and spliced into the parent
  (``segment_edit.py``, ``docs/time-domain-editing.md``).
- ``home``: every simulated unit eases to the home pose (to align leader and follower).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

import numpy as np


class Mode(StrEnum):
    """The runtime's modes (see the module's docstring); a ``str``, so it prints and compares as its name."""

    IDLE = "idle"
    RECORD = "record"
    PLAY = "play"
    RETOUCH = "retouch"
    HOME = "home"

    @property
    def replays(self) -> bool:
        """A recording runs in this mode (motion copying or ReTouch)."""
        return self in (Mode.PLAY, Mode.RETOUCH)

    @property
    def hand_unit(self) -> str | None:
        """The unit the operator's (virtual) hand drives in this mode: the leader in record, the
        editor in retouch, else None."""
        return {Mode.RECORD: "leader", Mode.RETOUCH: "editor"}.get(self)

    @property
    def runs_motion(self) -> bool:
        """A controller drives the arms along a take or a recording (record, play, retouch)."""
        return self in (Mode.RECORD, Mode.PLAY, Mode.RETOUCH)


HandUnit = Literal["leader", "editor"]


@dataclass(frozen=True)
class SetMode:
    """Start a mode (see the module's docstring). Refused unless the runtime is idle (or homing)."""

    mode: Mode | str  # a name that is no mode is refused by the runtime with the known ones


@dataclass(frozen=True)
class Stop:
    """End the running mode: save the take (record, retouch), hold the pose, go idle."""


@dataclass(frozen=True)
class SetAlpha:
    """ReTouch's internal-division ratio α, 0 <= alpha <= 1; live within one tick in ReTouch."""

    alpha: float


@dataclass(frozen=True)
class SetSpeed:
    """Speed factor k > 0 of the recording (k < 1 slows it down) for the next ``play`` or ``retouch``."""

    speed: float


@dataclass(frozen=True)
class SetSegment:
    """The segment the next ``retouch`` edits (``docs/time-domain-editing.md``).

    start, end: the segment [s] of the selected recording's own time (``start`` None: clear it,
    ReTouch edits the whole recording); edit_speed: the replay's speed relative to the
    recording's timing (×0.25 … ×5; ×0.5 plays it twice as slowly); blend: the α ramps' time
    [s]; pre_roll, post_roll: context [s] (None: the blend, at least 0.5 s); lead_in: play the
    recording from its start at its own speed up to the window, so the scene (a grasped
    object) is in the state the recording leaves it in. Refused during play and retouch.
    """

    start: float | None
    end: float | None = None
    edit_speed: float = 1.0
    blend: float = 0.5
    pre_roll: float | None = None
    post_roll: float | None = None
    lead_in: bool = False


@dataclass(frozen=True)
class SelectRecording:
    """Choose the store's recording ``name`` for ``play`` and ``retouch`` (loaded and checked now)."""

    name: str


@dataclass(frozen=True)
class SelectPolicy:
    """Choose the trained policy ``name`` (a folder of the store's ``policies/``) to lead
    ``play`` and ``retouch`` instead of a recording (loaded and checked now)."""

    name: str


@dataclass(frozen=True)
class SetHandTarget:
    """Move the virtual hand of a simulated unit (the console's drag handle).

    position: target of the hand site [m] (3,) in the world frame; rotation: target orientation
    as a quaternion (w, x, y, z) or None to leave orientation free; gripper: 0 = open .. 1 =
    closed, or None to leave the gripper free. ``SetHandTarget(unit, None)`` lets go. mode: the
    mode the sender drives the hand in (the console's drag in Record or ReTouch); when another
    mode runs by the time it arrives (that mode ended), it is ignored, not refused, and the hand
    stays as it is. None: whatever the mode (scripts, headless runs).
    """

    unit: HandUnit
    position: tuple[float, float, float] | None
    rotation: tuple[float, float, float, float] | None = None
    gripper: float | None = None
    mode: Mode | None = None

    def __post_init__(self) -> None:
        # Tuples keep commands hashable and cheap to pickle; accept arrays from callers.
        for name in ("position", "rotation"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, tuple(float(v) for v in np.asarray(value).ravel()))


@dataclass(frozen=True)
class EmergencyStop:
    """Software e-stop: a safe stop (damping, then torque off) from any mode, at once."""

    reason: str = "emergency stop"


@dataclass(frozen=True)
class ResetSafety:
    """Clear a finished safe stop: units are re-initialised and hold their poses (idle)."""


@dataclass(frozen=True)
class UseTrack:
    """Internal (the door sends it for ``SelectRecording`` and ``Runtime.use_recording``): replay
    a checked track in shared memory (``spec``: a ``tracks.TrackSpec``)."""

    spec: object


@dataclass(frozen=True, eq=False)
class UsePolicy:
    """Internal (the door sends it for ``SelectPolicy``): a checked policy's config and weights."""

    name: str
    spec: dict
    weights: dict


Command = (
    SetMode
    | Stop
    | SetAlpha
    | SetSpeed
    | SetSegment
    | SelectRecording
    | SelectPolicy
    | SetHandTarget
    | EmergencyStop
    | ResetSafety
    | UseTrack
    | UsePolicy
)
"""Every command the runtime accepts (``UseTrack`` and ``UsePolicy``: the door's own)."""


@dataclass(frozen=True)
class Envelope:
    """A command with the sender's sequence number, so its reply can be matched.

    reply: False for fire-and-forget commands (drag-handle targets at 30 Hz): no reply is
    published; a refusal is published as a ``REFUSED`` event (and the state's message) instead.
    """

    id: int
    command: Command | None = field(default=None)
    reply: bool = True
