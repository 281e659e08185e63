"""A recording's camera frames beside its joint traces: ``docs/camera_frames.png``.

Records a short simulated bilateral take (the headless recorder's scripted hand) unless a
recording is named, renders the robot's configured cameras (``[cameras]`` of robot.toml) from
the follower's recorded angles at the camera rate, puts them into a copy of the recording as
``/cameras/<cam>`` (the side file, then :func:`attach_cameras`, as a take does), reads them back
from the file and draws four instants of each camera over the follower's joint angles.

Run from the repository: ``MUJOCO_GL=egl python3 examples/02_camera_frames.py [NAME --data-dir DIR]``.
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from retouch_console.backend.plants.sim_arm import SimArm  # noqa: E402
from retouch_console.backend.plants.sim_camera import CameraRenderer, add_cameras  # noqa: E402
from retouch_console.backend.runtime.rig import desk_scene  # noqa: E402
from retouch_console.backend.store import RecordingStore  # noqa: E402
from retouch_console.backend.store.camera_file import CameraFileWriter, attach_cameras  # noqa: E402
from retouch_console.backend.store.cameras import camera_streams  # noqa: E402
from retouch_console.cli import main as cli  # noqa: E402
from retouch_console.robot import load_robot  # noqa: E402
from retouch_console.robot.cameras import load_cameras  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("name", nargs="?", help="recording to draw (default: record a 6 s take)")
    parser.add_argument("--data-dir", default=None)
    parser.add_argument("--out", default="docs/camera_frames.png")
    args = parser.parse_args()
    work = Path(tempfile.mkdtemp())
    if args.name is None:
        args.data_dir = str(work / "data")
        cli(["record", "--seconds", "6", "--data-dir", args.data_dir])
    source = RecordingStore(args.data_dir)
    name = args.name or source.names()[-1]
    rec = source.load(name)

    config = load_robot()
    setup = load_cameras(config)
    spec = desk_scene(config)
    add_cameras(spec, setup, config)
    arm = SimArm(config, spec)
    renderer = CameraRenderer(arm.model, setup)
    side = work / "take.cameras.h5"
    writer = CameraFileWriter(side, setup.names, (setup.height, setup.width, 3), setup.rate)
    for t in np.arange(rec.time[0], rec.time[-1], 1.0 / setup.rate):
        row = min(int(np.searchsorted(rec.time, t, side="right")) - 1, rec.n_samples - 1)
        arm.set_angles(rec.follower.angle[max(row, 0)])
        writer.append(float(t), renderer.render(arm.data.qpos.copy()))
    writer.close()
    copy = RecordingStore(work / "copy")
    copied = copy.save(rec, name)
    attach_cameras(copy.path(copied), side)
    streams = camera_streams(copy.path(copied))

    instants = np.linspace(rec.time[0], rec.time[-1], 6)[1:-1]
    fig = plt.figure(figsize=(11, 6.2), layout="constrained")
    grid = fig.add_gridspec(3, len(instants))
    for row, cam in enumerate(setup.names):
        stream = streams[cam]
        index = np.clip(np.searchsorted(stream.time, instants, side="right") - 1, 0, len(stream.time) - 1)
        for col, image in enumerate(next(stream.frames(index, block=len(index)))):
            ax = fig.add_subplot(grid[row, col])
            ax.imshow(image)
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{cam}  t = {stream.time[index[col]]:.2f} s", fontsize=9)
    traces = fig.add_subplot(grid[2, :])
    for j, joint in enumerate(rec.joint_names[:7]):
        traces.plot(rec.time, np.degrees(rec.follower.angle[:, j]), lw=1.2, label=joint)
    for t in instants:
        traces.axvline(t, color="0.4", lw=0.8, ls="--")
    traces.set_xlabel("time [s]")
    traces.set_ylabel("follower angle [deg]")
    traces.legend(ncol=4, fontsize=8, loc="upper right")
    rate = streams[setup.names[0]]
    traces.set_title(
        f"'{name}': {rec.duration:.1f} s at {rec.rate:g} Hz; cameras {', '.join(setup.names)} at "
        f"{setup.rate:g} Hz ({len(rate.time)} frames each, {setup.width}×{setup.height})",
        fontsize=9,
    )
    fig.savefig(args.out, dpi=110)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
