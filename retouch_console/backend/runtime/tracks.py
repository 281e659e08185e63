"""A recording's command track handed to the loop through shared memory (no file I/O in the loop).

The console's process loads a recording from the store (it shows it anyway), makes its checked
:class:`~retouch_console.backend.plants.recorded.Track` (``track_of``: shapes and finiteness,
once, here) and copies the command rows (θ_cmd, θ̇_cmd, τ_cmd, (N, n_joints) each) into a shared
block; the loop maps the block and replays the rows where they are: no copy and no scan in the
loop's process, whose interpreter lock a load and a check would hold for tens of milliseconds.
"""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

from retouch_console.backend.plants.recorded import Track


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


def share_track(track: Track, name: str) -> tuple[shared_memory.SharedMemory, TrackSpec]:
    """Copy a checked track's command rows into a new shared block (the caller unlinks it)."""
    rows, joints = track.angle.shape
    block = shared_memory.SharedMemory(create=True, size=max(8, 3 * rows * joints * 8))
    data = np.ndarray((3, rows, joints), np.float64, block.buf)
    data[0], data[1], data[2] = track.angle, track.velocity, track.torque
    del data  # no view may outlive the block's close
    return block, TrackSpec(block.name, rows, joints, float(track.rate), name, float(track.speed_factor))


def open_track(spec: TrackSpec) -> Track:
    """Map a shared track (the loop's side): its rows are views of the block, read-only.

    The mapping lives as long as any of those views does and goes with the last of them: the
    loop hands rows on (a reading in the published values, a controller's last step), so there
    is no moment at which closing it under them would be safe (``SharedMemory.close`` refuses
    then). Nothing is copied or checked here: the console's process checked the track.
    """
    block = shared_memory.SharedMemory(name=spec.block)
    data = np.ndarray((3, spec.rows, spec.joints), np.float64, block.buf)
    data.flags.writeable = False
    _leave_mapping_to_views(block)
    return Track(data[0], data[1], data[2], rate=spec.rate, speed_factor=spec.speed_factor)


def _leave_mapping_to_views(block: shared_memory.SharedMemory) -> None:
    """Drop ``block``'s own hold on its mapping and close its file descriptor: the memoryview
    the arrays were made from keeps the mapping, until the last array made of it is gone."""
    block._buf = block._mmap = None  # the arrays' memoryview holds the mapping from now on
    block.close()  # only the file descriptor is left to close (the mapping has its own)
