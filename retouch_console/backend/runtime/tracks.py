"""A recording's command track handed to the loop through shared memory (no file I/O in the loop).

The console's process loads a recording from the store (it shows it anyway) and copies its
command values (θ_cmd, θ̇_cmd, τ_cmd, (N, n_joints) each) into a shared block; the loop maps the
block without copying and replays it as the recorded leader. Loading and checking a file would
hold the interpreter lock in the loop for tens of milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np


@dataclass(frozen=True)
class TrackSpec:
    """What the loop needs to map a shared track: block name, rows, joints, rate [Hz], and the
    recording's name and speed factor (its lineage for the results' metadata)."""

    block: str
    rows: int
    joints: int
    rate: float
    name: str
    speed_factor: float


@dataclass(frozen=True)
class SharedCommand:
    angle: np.ndarray
    velocity: np.ndarray
    torque: np.ndarray


@dataclass(frozen=True)
class SharedMeta:
    speed_factor: float


class SharedTrack:
    """Recording-like view of a shared block: ``command``, ``rate``, ``duration``, ``meta``."""

    def __init__(self, spec: TrackSpec, block: shared_memory.SharedMemory) -> None:
        self.spec, self.block = spec, block
        data = np.ndarray((3, spec.rows, spec.joints), np.float64, block.buf)
        data.flags.writeable = False
        self.command = SharedCommand(data[0], data[1], data[2])
        self.rate = spec.rate
        self.meta = SharedMeta(spec.speed_factor)

    @property
    def n_samples(self) -> int:
        return self.spec.rows

    @property
    def duration(self) -> float:
        return self.spec.rows / self.spec.rate

    def close(self) -> None:
        self.command = None  # type: ignore[assignment]
        self.block.close()


def share_recording(recording, name: str) -> tuple[shared_memory.SharedMemory, TrackSpec]:
    """Copy a store recording's command track into a new shared block (the caller unlinks it)."""
    c = recording.command
    rows, joints = c.angle.shape
    block = shared_memory.SharedMemory(create=True, size=max(8, 3 * rows * joints * 8))
    data = np.ndarray((3, rows, joints), np.float64, block.buf)
    data[0], data[1], data[2] = c.angle, c.velocity, c.torque
    del data
    return block, TrackSpec(
        block.name, rows, joints, float(recording.rate), name, float(recording.meta.speed_factor)
    )


def open_track(spec: TrackSpec) -> SharedTrack:
    """Map a shared track (the loop's side)."""
    return SharedTrack(spec, shared_memory.SharedMemory(name=spec.block))
