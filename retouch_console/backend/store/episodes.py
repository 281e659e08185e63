"""Recordings as training episodes: the follower's and the command's signals at one rate.

Both dataset exports (ALOHA/ACT HDF5, LeRobot) go through here, so they agree on what an episode
holds: the follower's angle [rad], velocity [rad/s] and reaction torque [N·m] as the
observation, the command values (the leader's side: angle, velocity, torque) as the action, the
ReTouch ratio α, the parent time each sample came from and the per-sample edited mask when the
recording has them, and each camera's frame in effect at each sample. Both skip incomplete
takes (cut short by a safe stop, a fault or a crash) unless asked to keep them, and both offer
the bilateral layout (:data:`LAYOUTS`).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from retouch_console.backend.store.cameras import CameraStream, camera_streams
from retouch_console.backend.store.quality import is_accepted
from retouch_console.backend.store.recording import Recording
from retouch_console.backend.store.resample import (
    any_resample,
    check_output_rate,
    held_frame_index,
    hold_resample,
    linear_resample,
    output_count,
)
from retouch_console.backend.store.resample import lowpass_resample as _lowpass
from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError

#: Why a named recording was left out of an export (the values of ``load_episodes``'s skipped).
INCOMPLETE = "incomplete"
NOT_ACCEPTED = "not accepted"
#: The dataset layouts: ``joint`` (state = the follower's angle, action = the command angle, the
#: rest beside them) and ``bilateral`` (Bi-ACT's: state = the follower's angle, velocity and
#: reaction torque, action = the command's angle, velocity and torque, 3 J wide each).
LAYOUTS = ("joint", "bilateral")
#: What the bilateral layout's columns hold, in order, each J wide: (column suffix, follower's
#: Episode attribute, command's Episode attribute).
BILATERAL_PARTS = (
    ("angle", "state", "action"),
    ("velocity", "velocity", "action_velocity"),
    ("torque", "effort", "action_effort"),
)


@dataclass(frozen=True, eq=False)
class Episode:
    """One recording at the export rate ``rate`` [Hz]: M samples at ``time`` = k / rate [s] from
    the recording's first tick. Arrays are float64 (M, J) unless noted; the exporters cast."""

    name: str
    rate: float
    joint_names: tuple[str, ...]
    time: np.ndarray  # (M,) [s]
    state: np.ndarray  # follower angle [rad]
    velocity: np.ndarray  # follower velocity [rad/s]
    effort: np.ndarray  # follower reaction torque [N·m]
    action: np.ndarray  # command angle [rad]
    action_velocity: np.ndarray  # command velocity [rad/s]
    action_effort: np.ndarray  # command torque [N·m]
    alpha: np.ndarray | None  # (M,) the ReTouch ratio in effect, or None
    recording: Recording
    #: (M,) [s] the parent's time each sample came from (a derived recording's), or None
    source_time: np.ndarray | None = None
    #: (M,) bool: true where the sample covers an edited row (a derived recording's), or None
    edited: np.ndarray | None = None
    cameras: dict[str, CameraStream] = field(default_factory=dict)
    #: per camera, the frame (index into its stream) in effect at each sample (M,)
    frame_index: dict[str, np.ndarray] = field(default_factory=dict)
    #: (M,) bool: true at the samples :func:`pad_episode` appended, or None (never padded)
    is_pad: np.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.time.shape[0])

    def observation(self, layout: str) -> np.ndarray:
        """The state a policy observes, float64: (M, J) the follower's angle [rad] (``joint``),
        or (M, 3 J) its angle [rad], velocity [rad/s] and reaction torque [N·m] (``bilateral``)."""
        return self._columns(layout, 1)

    def command(self, layout: str) -> np.ndarray:
        """The action at each sample, the command in effect then (the leader's side), float64:
        (M, J) θ_cmd [rad] (``joint``), or (M, 3 J) θ_cmd [rad], θ̇_cmd [rad/s], τ_cmd [N·m]
        (``bilateral``)."""
        return self._columns(layout, 2)

    def _columns(self, layout: str, which: int) -> np.ndarray:
        check_layout(layout)
        if layout == "joint":
            return getattr(self, BILATERAL_PARTS[0][which])
        return np.concatenate([getattr(self, part[which]) for part in BILATERAL_PARTS], axis=1)


def check_layout(layout: str) -> str:
    """``layout`` if it is one of :data:`LAYOUTS`, else a one-line RecordingError."""
    if layout not in LAYOUTS:
        raise RecordingError(f"--layout {layout}: one of {', '.join(LAYOUTS)}")
    return layout


def column_names(joint_names: Sequence[str], layout: str) -> list[str]:
    """The names of the state's (and the action's) columns: the joints (``joint``), or
    ``<joint>.angle`` …, ``<joint>.velocity`` …, ``<joint>.torque`` … (``bilateral``)."""
    if check_layout(layout) == "joint":
        return list(joint_names)
    return [f"{j}.{suffix}" for suffix, _, _ in BILATERAL_PARTS for j in joint_names]


def pad_episode(ep: Episode, length: int) -> Episode:
    """``ep`` lengthened to ``length`` samples by repeating its last sample (every signal, α,
    the masks, each camera's frame; ``time`` goes on at the rate), with ``is_pad`` true at the
    appended samples: the arm holding its last pose. ``length`` below ``ep``'s is refused."""
    extra = length - ep.n_samples
    if extra < 0:
        raise RecordingError(f"'{ep.name}' has {ep.n_samples} samples, more than {length}")

    def hold(values: np.ndarray | None) -> np.ndarray | None:
        if values is None:
            return None
        return np.concatenate([values, np.repeat(values[-1:], extra, axis=0)])

    pad = np.zeros(length, dtype=bool)
    pad[ep.n_samples :] = True
    if ep.is_pad is not None:
        pad[: ep.n_samples] = ep.is_pad
    signals = ("state", "velocity", "effort", "action", "action_velocity", "action_effort", "alpha")
    return dataclasses.replace(
        ep,
        time=ep.time[0] + np.arange(length) / ep.rate,
        **{name: hold(getattr(ep, name)) for name in signals},
        source_time=hold(ep.source_time),
        edited=hold(ep.edited),
        frame_index={name: hold(index) for name, index in ep.frame_index.items()},
        is_pad=pad,
    )


def common_rate(recordings: Sequence[Recording], fps: float | None) -> float:
    """The export rate [Hz]: ``fps`` when given (checked against every recording), else the
    recordings' own rate when they share one (an error otherwise: give ``--fps``)."""
    if not recordings:
        raise RecordingError("no recordings to export")
    if fps is None:
        rates = sorted({float(r.rate) for r in recordings})
        if len(rates) > 1:
            listed = ", ".join(f"{r:g}" for r in rates)
            raise RecordingError(f"the recordings have different rates ({listed} Hz): give --fps")
        return rates[0]
    for rec in recordings:
        check_output_rate(rec.rate, float(fps))
    return float(fps)


def episode(rec: Recording, rate: float, cameras: dict[str, CameraStream] | None = None) -> Episode:
    """``rec`` at ``rate`` [Hz]: continuous signals low-passed and resampled (anti-aliased, see
    :mod:`resample`), α held, each camera's frame held (the last frame taken at or before a sample).

    When ``rec`` has them, ``source_time`` [s] is linearly interpolated at each sample, and
    ``edited`` is true at a sample when any tick it covers is edited (the ticks within half an
    output period of it: a one-tick edit is never dropped, see :func:`resample.any_resample`)."""

    def smooth(values: np.ndarray) -> np.ndarray:
        return _lowpass(values, rec.rate, rate)

    f, c = rec.follower, rec.command
    n_out = output_count(rec.n_samples, rec.rate, rate)
    time = rec.time[0] + np.arange(n_out) / rate
    alpha = None if rec.alpha is None else hold_resample(rec.alpha, rec.rate, rate)
    cameras = cameras or {}
    return Episode(
        name=rec.meta.name or "recording",
        rate=rate,
        joint_names=rec.joint_names,
        time=time,
        state=smooth(f.angle),
        velocity=smooth(f.velocity),
        effort=smooth(f.reaction_torque),
        action=smooth(c.angle),
        action_velocity=smooth(c.velocity),
        action_effort=smooth(c.torque),
        alpha=alpha,
        recording=rec,
        source_time=None if rec.source_time is None else linear_resample(rec.source_time, rec.rate, rate),
        edited=None if rec.edited is None else any_resample(rec.edited, rec.rate, rate),
        cameras=cameras,
        frame_index={name: held_frame_index(cam.time, time) for name, cam in cameras.items()},
    )


def load_episodes(
    store: RecordingStore,
    names: Sequence[str],
    fps: float | None,
    *,
    accepted_only: bool = False,
    include_incomplete: bool = False,
) -> tuple[list[Episode], dict[str, str]]:
    """Load ``names`` from ``store`` as episodes at one rate; returns (episodes, {name skipped:
    why, :data:`INCOMPLETE` or :data:`NOT_ACCEPTED`}, in the order named). An incomplete take
    (``meta.incomplete``: cut short by a safe stop, a fault or a crash) is skipped unless
    ``include_incomplete``, whatever its label: its motion stops where the take broke off, which
    a policy would learn as the task's end. Every recording must share the joints of the first,
    and the cameras too."""
    if not names:
        raise RecordingError("name at least one recording to export")
    if len(set(names)) != len(names):
        twice = sorted({n for n in names if list(names).count(n) > 1})
        raise RecordingError(f"recording named twice: {', '.join(twice)}")
    skipped: dict[str, str] = {}
    for n in names:
        if not include_incomplete and _incomplete(store, n):
            skipped[n] = INCOMPLETE
        elif accepted_only and not is_accepted(store, n):
            skipped[n] = NOT_ACCEPTED
    chosen = [n for n in names if n not in skipped]
    if not chosen:
        if all(why == NOT_ACCEPTED for why in skipped.values()):
            raise RecordingError(f"none of the {len(names)} recordings is labelled accepted")
        raise RecordingError(
            f"nothing to export: {describe_skipped(skipped)} (--include-incomplete keeps incomplete takes)"
        )
    recordings = [store.load(n) for n in chosen]
    first = recordings[0]
    for rec in recordings[1:]:
        if rec.joint_names != first.joint_names:
            raise RecordingError(
                f"'{rec.meta.name}' has joints {list(rec.joint_names)}, '{first.meta.name}' has"
                f" {list(first.joint_names)}: one dataset needs one joint set"
            )
    rate = common_rate(recordings, fps)
    streams = [camera_streams(store.path(n)) for n in chosen]
    for name, cams in zip(chosen[1:], streams[1:]):
        if {k: v.shape for k, v in cams.items()} != {k: v.shape for k, v in streams[0].items()}:
            raise RecordingError(
                f"'{name}' has cameras {_describe(cams)}, '{chosen[0]}' has {_describe(streams[0])}:"
                " one dataset needs the same cameras in every episode"
            )
    return [episode(rec, rate, cams) for rec, cams in zip(recordings, streams)], skipped


def _incomplete(store: RecordingStore, name: str) -> bool:
    """Whether ``name`` is marked incomplete (a recording that cannot be read is left to
    ``store.load``, which says what is wrong)."""
    info = store.info(name)
    return info.error is None and bool(info.meta.incomplete)


def describe_skipped(skipped: dict[str, str]) -> str:
    """``skipped`` in words: how many and which, per reason (e.g. "2 incomplete ('a', 'b')")."""
    parts = []
    for why, words in ((INCOMPLETE, "incomplete"), (NOT_ACCEPTED, "not labelled accepted")):
        names = [n for n, w in skipped.items() if w == why]
        if names:
            parts.append(f"{len(names)} {words} ({', '.join(repr(n) for n in names)})")
    return " and ".join(parts)


def _describe(cams: dict[str, CameraStream]) -> str:
    if not cams:
        return "none"
    return ", ".join(f"{k} {v.shape[1]}×{v.shape[0]}" for k, v in cams.items())


def integer_fps(rate: float) -> int:
    """``rate`` [Hz] as the whole number of frames per second a dataset format stores."""
    rounded = round(rate)
    if rounded < 1 or not math.isclose(rate, rounded, rel_tol=0, abs_tol=1e-6):
        raise RecordingError(f"rate {rate:g} Hz is not a whole number of frames per second: give --fps")
    return int(rounded)
