"""A segment edit's camera frames agree with its joint data at every instant: re-rendering the
child's recorded follower pose at each frame's time gives the stored frame, in the segment and
in the pre- and post-roll, where the splice fades the joints between the edit and the parent.
(Before, frames there were the edit take's own while the joints faded back to the parent:
≈ 1 px mean |Δ| at the post-roll's middle here, ≤ 0.03 px elsewhere.)"""

from __future__ import annotations

import contextlib
import io

import numpy as np
import pytest

from retouch_console.backend.plants.sim_camera import CameraRenderer
from retouch_console.backend.runtime.rig import build_sim_rig
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.cli import main
from retouch_console.robot import load_robot

#: Mean |Δ| [0..255 per channel] a re-rendered recorded pose may differ from its frame: the
#: encoders' 4096 ticks per turn (≤ 0.03 px measured on the parent's own frames).
AGREEMENT = 0.1


def _run(folder, *argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main([*argv, "--data-dir", str(folder), "--no-progress"])
    text = out.getvalue()
    if "cameras off:" in text:
        pytest.skip(text.split("cameras off:")[1].splitlines()[0].strip())
    assert status == 0, text
    return text.split("saved '")[1].split("'")[0]


@pytest.fixture(scope="module")
def edited(tmp_path_factory):
    """A 2.4 s take and its segment edit 1.0-1.8 s at ×0.5 with the scene camera (pre- and
    post-roll 0.5 s each: the window 0.5-2.3 s, all of whose frames are the edit's)."""
    folder = tmp_path_factory.mktemp("segment-frames")
    parent = _run(folder, "record", "--seconds", "2.4")  # the child's window has the edit's frames
    child = _run(
        folder,
        "retouch",
        parent,
        "--segment",
        "1.0-1.8",
        "--edit-speed",
        "0.5",
        "--alpha",
        "0.5",
        "--cameras",
        "scene",
    )
    return RecordingStore(folder), parent, child


def _disagreement(store, name: str) -> tuple[np.ndarray, np.ndarray]:
    """(frame times [s], mean |Δ| of each frame against the recorded follower pose re-rendered)."""
    config = load_robot()
    setup = config.cameras.choose(["scene"])
    arm = build_sim_rig(config, cameras=setup, units=("follower",)).follower
    renderer = CameraRenderer(arm.model, setup)
    rec = store.load(name)
    stream = camera_streams(store.path(name))["scene"]
    frames = np.concatenate(list(stream.frames(np.arange(len(stream.time)))))
    angle = rec.follower.angle
    out = []
    try:
        for frame, t in zip(frames, stream.time):
            arm.set_angles(np.array([np.interp(t, rec.time, angle[:, j]) for j in range(angle.shape[1])]))
            image = renderer.render(arm.data.qpos.copy())["scene"]
            out.append(np.abs(image.astype(int) - frame).mean())
    finally:
        renderer.close()
    return stream.time, np.array(out)


@pytest.mark.slow
def test_every_frame_of_a_segment_edit_shows_its_instants_joint_data(edited):
    store, parent, child = edited
    rec = store.load(child)
    times, error = _disagreement(store, child)
    edited_time = rec.time[rec.edited]
    rolls = ((times > edited_time[0]) & (times < 1.0)) | ((times > 1.8) & (times < edited_time[-1]))
    assert rolls.sum() >= 20  # the pre- and post-roll's frames are checked, not only the segment's
    worst = int(np.argmax(error))
    assert error.max() <= AGREEMENT, f"{error.max():.3f} at {times[worst]:.3f} s"
