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
recording, the rate, joints and lineage. What ACT itself must still be told is in
``docs/recording-format.md``.
"""

from __future__ import annotations

import os
import re
from collections.abc import Sequence
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.episodes import Episode, load_episodes
from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError

#: How an exported episode file is named (ACT's loader builds this name from the index).
EPISODE_NAME = "episode_{index}.hdf5"
_EPISODE_FILE = re.compile(r"episode_\d+\.hdf5")
#: Compression of the image datasets (gzip: every HDF5 tool reads it; level 1: fast).
IMAGE_COMPRESSION = {"compression": "gzip", "compression_opts": 1}


def existing_episodes(out: Path) -> list[Path]:
    """The ``episode_N.hdf5`` files already in ``out``."""
    if not out.is_dir():
        return []
    return sorted(p for p in out.iterdir() if _EPISODE_FILE.fullmatch(p.name))


def write_episode(ep: Episode, path: Path) -> None:
    """Write one episode as an ALOHA/ACT file at ``path`` (replaced atomically)."""
    tmp = temporary_path(path.parent, path.stem)
    meta = ep.recording.meta
    try:
        with h5py.File(tmp, "w") as f:
            f.attrs["sim"] = meta.backend == "simulation"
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
            obs["qpos"] = ep.state.astype(np.float32)
            obs["qvel"] = ep.velocity.astype(np.float32)
            obs["effort"] = ep.effort.astype(np.float32)
            f["action"] = ep.action.astype(np.float32)
            f["action_velocity"] = ep.action_velocity.astype(np.float32)
            f["action_effort"] = ep.action_effort.astype(np.float32)
            f["time"] = (ep.time - ep.time[0]).astype(np.float32)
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
    force: bool = False,
) -> tuple[list[tuple[str, Path]], list[str]]:
    """Write ``names`` as ``out/episode_0.hdf5`` … at ``fps`` [Hz] (None: the recordings' common
    rate); returns ((name, file) per episode, names skipped as not accepted). A folder that already
    holds episode files is refused unless ``force``, which removes them first (a stale
    ``episode_7`` would otherwise join a five-episode dataset)."""
    folder = Path(out)
    episodes, skipped = load_episodes(store, names, fps, accepted_only=accepted_only)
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
        write_episode(ep, path)
        written.append((ep.name, path))
    fsync_path(folder)
    return written, skipped
