"""Export recordings as ALOHA/ACT episodes: ``episode_0.hdf5``, ``episode_1.hdf5`` … in a folder.

One file per recording, in the order given, all at one rate. What ACT's loader reads:

- ``attrs['sim']`` (bool): true for a simulated take;
- ``/observations/qpos``, ``/observations/qvel``, ``/observations/effort`` (T, J) float32: the
  follower's angle [rad], velocity [rad/s] and reaction torque [N·m];
- ``/action`` (T, J) float32: the command angle [rad] (the leader's side);
- ``/observations/images/<cam>`` (T, H, W, 3) uint8, one chunk per frame, when the recording has
  cameras: the frame in effect at each sample.

Beside them, for bilateral imitation learning (Bi-ACT and kin train on the leader's torque too):
``/action_velocity`` [rad/s], ``/action_effort`` [N·m], ``/time`` [s] (T,) and ``/alpha`` (T,)
when the recording has a per-tick ReTouch ratio; for a recording derived by a segment ReTouch
or a re-timing, ``/edited`` (T,) uint8 (1 where the sample covers a row the edit changed, 0
where it is the parent's own; the recording file's convention) and ``/source_time`` (T,)
float64 [s] (the parent's time each sample came from, on the parent's clock: not rebased like
``/time``, and float64 because that clock need not start at 0). Attributes name the source
recording, the rate, joints and lineage.

Options for ACT's own code (``docs/recording-format.md`` lists what it still needs):

- ``layout="bilateral"``: ``qpos`` is the follower's angle, velocity and reaction torque and
  ``action`` the command's angle, velocity and torque at the same sample, (T, 3 J) each;
- ``pad_state=N``: ``qpos``, ``qvel`` and ``action`` zero-padded to N columns (ACT's model is
  built for 14), the real width in ``attrs['state_dim']`` and the columns' names in
  ``attrs['state_names']``;
- ``equal_length``: every episode lengthened to the longest by repeating its last sample (ACT's
  statistics stack the episodes and its batches collate them, both needing one T), with
  ``/is_pad`` (T,) uint8, 1 at the appended samples, and the real length in ``attrs['length']``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.episodes import (
    Episode,
    check_layout,
    column_names,
    load_episodes,
    pad_episode,
)
from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError

#: How an exported episode file is named (ACT's loader builds this name from the index).
EPISODE_NAME = "episode_{index}.hdf5"
_EPISODE_FILE = re.compile(r"episode_\d+\.hdf5")
#: The state (and action) width ACT's model is built for: two 7-joint ALOHA arms, grippers included.
ACT_STATE_DIM = 14
#: Compression of the image datasets (gzip: every HDF5 tool reads it; level 1: fast).
IMAGE_COMPRESSION = {"compression": "gzip", "compression_opts": 1}


def existing_episodes(out: Path) -> list[Path]:
    """The ``episode_N.hdf5`` files already in ``out``."""
    if not out.is_dir():
        return []
    return sorted(p for p in out.iterdir() if _EPISODE_FILE.fullmatch(p.name))


def _padded(values: np.ndarray, width: int | None) -> np.ndarray:
    """``values`` (T, D) as float32, zero columns appended up to ``width`` (None: as they are)."""
    values = values.astype(np.float32)
    if width is None or width == values.shape[1]:
        return values
    return np.pad(values, ((0, 0), (0, width - values.shape[1])))


def write_episode(ep: Episode, path: Path, *, layout: str = "joint", pad_state: int | None = None) -> None:
    """Write one episode as an ALOHA/ACT file at ``path`` (replaced atomically), in ``layout``,
    ``qpos``/``qvel``/``action`` zero-padded to ``pad_state`` columns when given."""
    tmp = temporary_path(path.parent, path.stem)
    meta = ep.recording.meta
    bilateral = check_layout(layout) == "bilateral"
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["sim"] = meta.backend == "simulation"
            f.attrs["layout"] = np.bytes_(layout.encode())
            f.attrs["incomplete"] = bool(meta.incomplete)
            names = column_names(ep.joint_names, layout)
            f.attrs["state_dim"] = len(names)  # the real width, before any padding
            f.attrs["state_names"] = np.array([n.encode() for n in names])
            if pad_state is not None:
                f.attrs["padded_to"] = int(pad_state)
            f.attrs["length"] = int(ep.n_samples if ep.is_pad is None else np.count_nonzero(~ep.is_pad))
            f.attrs["source"] = np.bytes_(ep.name.encode())
            f.attrs["rate"] = float(ep.rate)
            f.attrs["source_rate"] = float(ep.recording.rate)
            f.attrs["joint_names"] = np.array([j.encode() for j in ep.joint_names])
            for key in ("robot", "backend", "controller", "operation", "created", "parent", "outcome"):
                value = getattr(meta, key)
                if value is not None:
                    f.attrs[key] = np.bytes_(str(value).encode())
            f.attrs["speed_factor"] = float(meta.speed_factor)
            if meta.alpha is not None:
                f.attrs["alpha"] = float(meta.alpha)
            obs = f.create_group("observations")
            obs["qpos"] = _padded(ep.observation(layout), pad_state)
            obs["qvel"] = _padded(ep.velocity, pad_state)
            obs["effort"] = ep.effort.astype(np.float32)
            f["action"] = _padded(ep.command(layout), pad_state)
            if not bilateral:  # else inside /action
                f["action_velocity"] = ep.action_velocity.astype(np.float32)
                f["action_effort"] = ep.action_effort.astype(np.float32)
            f["time"] = (ep.time - ep.time[0]).astype(np.float32)
            if ep.is_pad is not None:
                f["is_pad"] = ep.is_pad.astype(np.uint8)
            if ep.alpha is not None:
                f["alpha"] = ep.alpha.astype(np.float32)
            if ep.edited is not None:
                f["edited"] = ep.edited.astype(np.uint8)
            if ep.source_time is not None:
                f["source_time"] = ep.source_time.astype(np.float64)
            if ep.cameras:
                images = obs.create_group("images")
                for name, cam in ep.cameras.items():
                    shape = (ep.n_samples, *cam.shape)
                    ds = images.create_dataset(
                        name, shape, np.uint8, chunks=(1, *cam.shape), **IMAGE_COMPRESSION
                    )
                    row = 0
                    for block in cam.frames(ep.frame_index[name]):
                        ds[row : row + block.shape[0]] = block
                        row += block.shape[0]
        fsync_path(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot write ({exc.strerror or exc})") from None
    finally:
        tmp.unlink(missing_ok=True)


def export_aloha(
    store: RecordingStore,
    names: Sequence[str],
    out: str | os.PathLike,
    *,
    fps: float | None = None,
    accepted_only: bool = False,
    include_incomplete: bool = False,
    force: bool = False,
    layout: str = "joint",
    pad_state: int | None = None,
    equal_length: bool = False,
) -> tuple[list[tuple[str, Path]], dict[str, str]]:
    """Write ``names`` as ``out/episode_0.hdf5`` … at ``fps`` [Hz] (None: the recordings' common
    rate); returns ((name, file) per episode, {name skipped: why}, see :func:`load_episodes`).
    ``layout``, ``pad_state`` and ``equal_length``: see the module's docstring. A folder that
    already holds episode files is refused unless ``force``, which removes them first (a stale
    ``episode_7`` would otherwise join a five-episode dataset)."""
    folder = Path(out)
    check_layout(layout)
    if pad_state is not None and pad_state < 1:
        raise RecordingError(f"--pad-state {pad_state}: a number of columns, at least 1")
    episodes, skipped = load_episodes(
        store, names, fps, accepted_only=accepted_only, include_incomplete=include_incomplete
    )
    width = len(column_names(episodes[0].joint_names, layout))
    if pad_state is not None and pad_state < width:
        raise RecordingError(
            f"--pad-state {pad_state}: the {layout} layout's state is {width} columns wide, more than"
            f" {pad_state}; ACT's model then needs its state dimension set to {width}"
            " (docs/recording-format.md)"
        )
    if equal_length:
        longest = max(ep.n_samples for ep in episodes)
        episodes = [pad_episode(ep, longest) for ep in episodes]
    stale = existing_episodes(folder)
    if stale and not force:
        raise RecordingError(
            f"{folder}: already holds {len(stale)} episode file(s) ({stale[0].name} …); nothing was"
            " overwritten (--force replaces them)"
        )
    try:
        folder.mkdir(parents=True, exist_ok=True)
        for path in stale:
            path.unlink()
    except OSError as exc:
        raise RecordingError(f"{folder}: cannot prepare the folder ({exc.strerror or exc})") from None
    written = []
    for index, ep in enumerate(episodes):
        path = folder / EPISODE_NAME.format(index=index)
        write_episode(ep, path, layout=layout, pad_state=pad_state)
        written.append((ep.name, path))
    fsync_path(folder)
    return written, skipped
