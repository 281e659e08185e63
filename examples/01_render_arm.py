"""Render the simulated CRANE-X7 with MuJoCo's offscreen renderer: ``docs/crane_x7.png``.

Run from the repository: ``MUJOCO_GL=egl python3 examples/01_render_arm.py [--out PNG]`` (the
picture goes to ``--out``, by default ``docs/crane_x7.png``).
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

from retouch_console.robot import load_robot  # noqa: E402
from retouch_console.robot.description import showcase_spec  # noqa: E402

POSES = {
    "zero pose": np.zeros(8),
    "reaching": np.array([0.9, 0.5, 0.0, -1.7, 0.0, -0.9, 0.0, 0.6]),
}


def render(config, q: np.ndarray, width: int = 480, height: int = 560) -> np.ndarray:
    model = showcase_spec(config).compile()
    data = mujoco.MjData(model)
    for name, value in zip(config.joint_names, q):
        data.qpos[model.joint(name).qposadr[0]] = value
    data.qpos[model.joint("gripper_finger_b").qposadr[0]] = q[-1]
    mujoco.mj_forward(model, data)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = [0.0, 0.0, 0.3]
    camera.distance, camera.azimuth, camera.elevation = 1.15, 150.0, -15.0
    with mujoco.Renderer(model, height, width) as renderer:
        renderer.update_scene(data, camera)
        return renderer.render()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parents[1] / "docs" / "crane_x7.png"
    parser.add_argument("--out", type=Path, default=default, help="the picture (PNG)")
    out = parser.parse_args().out
    config = load_robot()
    images = [render(config, q) for q in POSES.values()]
    Image.fromarray(np.concatenate(images, axis=1)).save(out)
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
