"""Export recordings as a LeRobot dataset, through LeRobot's own API (no hand-written parquet).

One episode per recording, in the order given, at one integer rate (``--fps``, anti-aliased,
see :mod:`resample`). Features, each float32 and named by joint:

- ``observation.state`` / ``observation.velocity`` / ``observation.effort``: the follower's
  angle [rad], velocity [rad/s] and reaction torque [N·m];
- ``action`` / ``action.velocity`` / ``action.effort``: the command values (the leader's side)
  θ_cmd [rad], θ̇_cmd [rad/s], τ_cmd [N·m];
- ``observation.alpha``: the ReTouch ratio in effect, the same for every joint, when any
  recording has one (0 for a recording without: a bilateral take's command is the leader's
  alone, α = 0);
- ``edited``: 1 where the sample covers a row an edit changed, 0 where it is the parent's own,
  the same for every joint, when any recording has ``/edited`` (0 throughout for one without:
  an original is all its own). Not an ``observation.*`` key, so policies do not take it as an
  input; it is there to weight or filter the edited samples in training;
- ``observation.images.<cam>``: a video per camera (or PNG images, lossless), when the
  recordings have cameras.

With ``layout="bilateral"`` (Bi-ACT's), ``observation.state`` is the follower's angle, velocity
and reaction torque and ``action`` the command's angle, velocity and torque at the same sample,
each (3 J,) and named ``<joint>.angle`` … ``<joint>.velocity`` … ``<joint>.torque``: the only
two joint features LeRobot's policies (ACT, Diffusion) read, so force reaches them. The four
separate velocity and effort features are then left out (they are inside those two).

LeRobot is an optional dependency (``pip install 'retouch-console[lerobot]'``): it is imported
only here, when an export runs. A failed import ends in one line naming what is missing.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from retouch_console.backend.store.episodes import (
    Episode,
    check_layout,
    column_names,
    integer_fps,
    load_episodes,
)
from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError

#: The one-line hint when LeRobot is not installed.
MISSING_LEROBOT = (
    "export-lerobot needs LeRobot, which is not installed: pip install 'retouch-console[lerobot]'"
)
#: LeRobot's extra (from 0.6) that holds its dataset stack.
DATASET_EXTRA = "dataset"
#: The task text of every frame when none is given.
DEFAULT_TASK = "bilateral teleoperation demonstration"
#: Joint-named features: feature key → (Episode attribute, what it is).
JOINT_FEATURES = {
    "observation.state": "state",
    "observation.velocity": "velocity",
    "observation.effort": "effort",
    "action": "action",
    "action.velocity": "action_velocity",
    "action.effort": "action_effort",
}
#: The joint features of the bilateral layout, each (3 J,): feature key → Episode method.
BILATERAL_FEATURES = {"observation.state": "observation", "action": "command"}


def lerobot_dataset_class() -> Any:
    """LeRobot's ``LeRobotDataset``, or a one-line RecordingError saying what is missing and
    the pip command that installs it."""
    try:
        from lerobot.datasets.lerobot_dataset import LeRobotDataset
    except ImportError as exc:
        raise RecordingError(import_failure(exc)) from None
    return LeRobotDataset


def import_failure(exc: ImportError) -> str:
    """The one line for a failed import of LeRobot's dataset module: :data:`MISSING_LEROBOT`
    when LeRobot is not installed at all; else the ImportError's own text (what is missing, such
    as LeRobot ≥ 0.6's "'datasets' is required …" when its ``[dataset]`` extra was left out)
    and the command that fixes it for the LeRobot installed."""
    try:
        installed = metadata.distribution("lerobot")
    except metadata.PackageNotFoundError:
        return MISSING_LEROBOT
    version = installed.version
    # From 0.6 LeRobot keeps its dataset stack (datasets, pyarrow, av, torchcodec) in the extra
    # "dataset"; before, its own requirements held it, and reinstalling that version brings back
    # what is missing. The version is pinned so the fix neither upgrades nor downgrades LeRobot.
    extras = installed.metadata.get_all("Provides-Extra") or []
    fix = f"lerobot[{DATASET_EXTRA}]=={version}" if DATASET_EXTRA in extras else f"lerobot=={version}"
    reason = " ".join(str(exc).split()) or type(exc).__name__  # one line, whatever the message
    return f"export-lerobot cannot import LeRobot {version}'s dataset module ({reason}): pip install '{fix}'"


def features(
    episodes: Sequence[Episode], videos: bool = True, layout: str = "joint"
) -> dict[str, dict[str, Any]]:
    """LeRobot's feature description of these episodes (same joints and cameras in all) in
    ``layout`` (see the module's docstring); camera frames as videos, or with ``videos`` False as
    lossless PNG images."""
    first = episodes[0]
    joints = list(first.joint_names)
    if check_layout(layout) == "bilateral":
        names = column_names(joints, layout)
        out: dict[str, dict[str, Any]] = {
            key: {"dtype": "float32", "shape": (len(names),), "names": names} for key in BILATERAL_FEATURES
        }
    else:
        out = {key: {"dtype": "float32", "shape": (len(joints),), "names": joints} for key in JOINT_FEATURES}
    if any(ep.alpha is not None for ep in episodes):
        out["observation.alpha"] = {"dtype": "float32", "shape": (len(joints),), "names": joints}
    if any(ep.edited is not None for ep in episodes):
        out["edited"] = {"dtype": "float32", "shape": (len(joints),), "names": joints}
    for name, cam in first.cameras.items():
        out[f"observation.images.{name}"] = {
            "dtype": "video" if videos else "image",
            "shape": cam.shape,
            "names": ["height", "width", "channels"],
        }
    return out


def episode_frames(
    ep: Episode, with_alpha: bool, with_edited: bool = False, layout: str = "joint"
) -> dict[str, np.ndarray]:
    """The non-image features of ``ep`` in ``layout`` as (M, …) float32 arrays, by feature key."""
    if check_layout(layout) == "bilateral":
        out = {key: getattr(ep, fn)(layout).astype(np.float32) for key, fn in BILATERAL_FEATURES.items()}
    else:
        out = {key: getattr(ep, attr).astype(np.float32) for key, attr in JOINT_FEATURES.items()}
    joints = len(ep.joint_names)
    if with_alpha:
        alpha = ep.alpha if ep.alpha is not None else np.zeros(ep.n_samples)
        # One value per joint: the ratio each joint's command was mixed with. (A (1,) feature
        # would be the natural shape, but LeRobot 0.4 stores one through float(array), which
        # numpy ≥ 2.4 refuses.)
        out["observation.alpha"] = np.repeat(alpha.astype(np.float32)[:, None], joints, axis=1)
    if with_edited:
        edited = ep.edited if ep.edited is not None else np.zeros(ep.n_samples, dtype=bool)
        # One value per joint too, for the same reason (an edit changes every joint's row).
        out["edited"] = np.repeat(edited.astype(np.float32)[:, None], joints, axis=1)
    return out


def export_lerobot(
    store: RecordingStore,
    names: Sequence[str],
    out: str | os.PathLike,
    *,
    fps: float | None = None,
    accepted_only: bool = False,
    include_incomplete: bool = False,
    task: str | None = None,
    repo_id: str | None = None,
    videos: bool = True,
    layout: str = "joint",
) -> tuple[Any, dict[str, str]]:
    """Write ``names`` as a LeRobot dataset in the new folder ``out``; returns (the finalized
    ``LeRobotDataset``, {name skipped: why}, see :func:`load_episodes`). ``repo_id`` defaults
    to ``local/<folder name>`` (the dataset stays on disk; nothing is uploaded). Camera frames
    are encoded as videos (LeRobot's encoder), or with ``videos`` False stored as PNG images.
    ``layout``: ``joint`` or ``bilateral`` (the module's docstring)."""
    check_layout(layout)
    LeRobotDataset = lerobot_dataset_class()
    root = Path(out)
    if root.exists():
        raise RecordingError(f"{root}: already exists; a LeRobot dataset is written into a new folder")
    episodes, skipped = load_episodes(
        store, names, fps, accepted_only=accepted_only, include_incomplete=include_incomplete
    )
    rate = integer_fps(episodes[0].rate)
    feats = features(episodes, videos, layout)
    with_alpha = "observation.alpha" in feats
    with_edited = "edited" in feats
    robot = {ep.recording.meta.robot for ep in episodes}
    dataset = LeRobotDataset.create(
        repo_id=repo_id or f"local/{root.name}",
        fps=rate,
        features=feats,
        root=root,
        robot_type=robot.pop() if len(robot) == 1 else None,
        use_videos=videos and bool(episodes[0].cameras),
    )
    text = task or DEFAULT_TASK
    try:
        for ep in episodes:
            arrays = episode_frames(ep, with_alpha, with_edited, layout)
            images = {name: _frames_of(ep, name) for name in ep.cameras}
            for row in range(ep.n_samples):
                frame: dict[str, Any] = {key: values[row] for key, values in arrays.items()}
                for name, frames in images.items():
                    frame[f"observation.images.{name}"] = next(frames)
                frame["task"] = text
                dataset.add_frame(frame)
            dataset.save_episode()
    finally:
        dataset.finalize()
    return dataset, skipped


def _frames_of(ep: Episode, camera: str):
    """Camera ``camera``'s frame at each sample of ``ep``, one (H, W, 3) uint8 at a time."""
    for block in ep.cameras[camera].frames(ep.frame_index[camera]):
        yield from block
