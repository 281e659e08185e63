"""Recordings as a bilateral policy's training pairs (the Sakaino/Tsuji form).

Input at policy step t: the follower's angle θ [rad], velocity θ̇ [rad/s] and reaction torque
τ_res [N·m] of every joint (3 n channels). Target: the command values — what the follower was
told to track, the leader in a bilateral take, the blend in a ReTouch take, the edit in an
edited one — θ_cmd, θ̇_cmd, τ_cmd at step t + 1 (3 n channels). The angle is learnt relative
to the follower's angle at t (θ_cmd(t + 1) − θ(t): a step's move, hundredths of a radian, on a
scale of its own; learnt absolute, the same network's angle error was 0.2–2 rad within 2 s of
a run, and the run diverged); the policy adds the follower's angle back
(:data:`TARGET_ANGLE`). The 500 Hz rows are decimated to
the policy rate (``[policy] rate``); each of the ``decimation`` phases is a sequence of its own,
so no row is thrown away (the CRANE-X7 anchor's augmentation).

Any recording may be used (original, copied, sped-up, re-timed, ReTouched, segment-edited); one
of another robot, another control rate, or with a non-finite value is refused with one line.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from retouch_console.backend.learn.normalizer import Normalizer
from retouch_console.errors import RefusedError

#: The follower's signals a policy reads, in channel order (each n joints wide).
INPUT_SIGNALS = ("angle", "velocity", "reaction_torque")
#: The command values it predicts, in channel order.
TARGET_SIGNALS = ("angle", "velocity", "torque")
#: How the target angle is learnt: relative to the follower's angle one step before.
TARGET_ANGLE = "follower-relative"


@dataclass(frozen=True)
class Sequence:
    """One phase of one recording at the policy rate: inputs (T, 3n) and targets (T, 3n), the
    target row k being the command one policy step after input row k."""

    recording: str
    phase: int
    inputs: np.ndarray
    targets: np.ndarray


@dataclass(frozen=True)
class Source:
    """A recording a policy was trained on: its name, how it was made, its edited share."""

    name: str
    operation: str
    edited_share: float  # rows an edit changed / rows (0 for an original)
    duration: float  # [s]


@dataclass(frozen=True)
class TrainingSet:
    """Every sequence, the normalisers fitted on them, and where they came from."""

    sequences: tuple[Sequence, ...]
    inputs: Normalizer
    targets: Normalizer
    sources: tuple[Source, ...]
    rate: float  # policy rate [Hz]
    decimation: int  # control ticks per policy step
    #: where the recordings start: the mean of their first command rows (3n,) [rad, rad/s, N·m]
    #: (the policy as a leader starts there: the follower eases into its angle first)
    start: np.ndarray | None = None

    @property
    def duration(self) -> float:
        """The longest recording [s] (how long the policy leads by default)."""
        return max(s.duration for s in self.sources)

    @property
    def n_pairs(self) -> int:
        return sum(s.inputs.shape[0] for s in self.sequences)


def bilateral_rows(recording) -> tuple[np.ndarray, np.ndarray]:
    """(inputs, commands), (N, 3n) each, at the control rate: the follower's θ, θ̇, τ_res and
    the command's θ, θ̇, τ, joint-major within each signal."""
    follower = recording.units.get("follower")
    if follower is None:
        raise RefusedError(f"'{recording.meta.name}': no follower to learn from")
    inputs = np.concatenate([getattr(follower, s) for s in INPUT_SIGNALS], axis=1)
    targets = np.concatenate([getattr(recording.command, s) for s in TARGET_SIGNALS], axis=1)
    return inputs, targets


def check_recording(recording, config) -> None:
    """One line (RefusedError) unless ``recording`` can train a policy of ``config``'s robot."""
    name, meta = recording.meta.name or "recording", recording.meta
    if meta.robot != config.name:
        raise RefusedError(f"'{name}' is of robot '{meta.robot}', not '{config.name}'")
    control_rate = 1.0 / config.control.period
    if abs(recording.rate - control_rate) > 1e-6 * control_rate:
        raise RefusedError(
            f"'{name}' runs at {recording.rate:g} Hz, not the control rate {control_rate:g} Hz"
        )
    if list(recording.joint_names) != list(config.joint_names):
        raise RefusedError(f"'{name}' has other joints than {config.name}'s")
    inputs, targets = bilateral_rows(recording)
    bad = ~(np.isfinite(inputs).all(axis=1) & np.isfinite(targets).all(axis=1))
    if bad.any():
        raise RefusedError(
            f"'{name}' has {int(bad.sum())} rows with non-finite values (first at row {int(np.argmax(bad))})"
        )


def sequences_of(recording, decimation: int) -> list[Sequence]:
    """Every phase of ``recording`` decimated by ``decimation``, as (input t, target t + 1)."""
    inputs, targets = bilateral_rows(recording)
    n = len(recording.joint_names)
    out = []
    for phase in range(decimation):
        x, y = inputs[phase::decimation], targets[phase::decimation]
        if x.shape[0] >= 2:  # one step needs two rows
            target = y[1:].copy()
            target[:, :n] -= x[:-1, :n]  # TARGET_ANGLE: the move from the follower's angle
            out.append(Sequence(recording.meta.name, phase, x[:-1].copy(), target))
    return out


def absolute(prediction: np.ndarray, follower: np.ndarray) -> np.ndarray:
    """A prediction (..., 3n) in the channels' units with the follower's angle (..., 3n inputs)
    added back to its angle (:data:`TARGET_ANGLE`)."""
    out = np.array(prediction, dtype=float)
    n = out.shape[-1] // 3
    out[..., :n] += follower[..., :n]
    return out


def source_of(recording) -> Source:
    edited = recording.edited
    share = float(np.mean(edited)) if edited is not None and edited.shape[0] else 0.0
    return Source(recording.meta.name, recording.meta.operation, share, recording.duration)


def training_set(recordings: list, config) -> TrainingSet:
    """The training set of ``recordings`` for ``config``'s robot at its ``[policy]`` rate.

    Every recording is checked first (one line for the first that cannot be used); the
    normalisers are fitted on every pair of every phase."""
    if not recordings:
        raise RefusedError("no recordings to train on")
    for recording in recordings:
        check_recording(recording, config)
    decimation = config.policy.decimation(1.0 / config.control.period)
    sequences = [s for recording in recordings for s in sequences_of(recording, decimation)]
    if not sequences:
        raise RefusedError(f"the recordings are too short for one policy step ({decimation} ticks)")
    return TrainingSet(
        sequences=tuple(sequences),
        inputs=Normalizer.fit([s.inputs for s in sequences]),
        targets=Normalizer.fit([s.targets for s in sequences]),
        sources=tuple(source_of(r) for r in recordings),
        rate=config.policy.rate,
        decimation=decimation,
        start=np.mean([bilateral_rows(r)[1][0] for r in recordings], axis=0),
    )
