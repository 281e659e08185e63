"""Rendered cameras of a simulated scene (MuJoCo's offscreen renderer).

:func:`add_cameras` puts the robot's cameras (``[cameras]`` of ``robot.toml``) into a scene's
MjSpec before it is compiled: "world" cameras on the world body, "hand" cameras on the
follower's hand link. :class:`CameraRenderer` draws them from a private copy of the scene's state
(its own MjData, filled from a snapshot of ``qpos``), so rendering never touches the data the
control loop steps; it must be made and used in one thread (it owns an OpenGL context; set
``MUJOCO_GL=egl`` on a machine without a display).
"""

from __future__ import annotations

import mujoco
import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.cameras import CameraSetup
from retouch_console.robot.config import RobotConfig

#: Prefix of the cameras' names inside the MuJoCo model (apart from the scene's own cameras).
MODEL_PREFIX = "camera/"


def add_cameras(spec: mujoco.MjSpec, setup: CameraSetup, config: RobotConfig, prefix: str = "") -> None:
    """Add every camera of ``setup`` to ``spec`` (the follower's arm named with ``prefix``)."""
    for cam in setup.cameras:
        if cam.mount == "world":
            body = spec.worldbody
        else:
            body = spec.body(prefix + config.hand_link)
            if body is None:
                raise ConfigError(
                    f"camera '{cam.name}': the scene has no hand link '{prefix + config.hand_link}'"
                )
        element = body.add_camera(name=MODEL_PREFIX + cam.name, pos=list(cam.position), fovy=cam.fovy_deg)
        element.alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
        element.alt.xyaxes = cam.xyaxes().tolist()


class CameraRenderer:
    """Renders the cameras of ``setup`` from a compiled ``model`` that has them (:func:`add_cameras`).

    ``render(qpos)`` → {name: (height, width, 3) uint8 RGB}. Made in the thread that renders.
    """

    def __init__(self, model: mujoco.MjModel, setup: CameraSetup) -> None:
        self.setup = setup
        self.names = setup.names
        self.model = model
        self.data = mujoco.MjData(model)
        for name in setup.names:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, MODEL_PREFIX + name) < 0:
                raise ConfigError(f"camera '{name}' is not in the scene (add_cameras before compiling)")
        if setup.width > model.vis.global_.offwidth or setup.height > model.vis.global_.offheight:
            model.vis.global_.offwidth = max(setup.width, model.vis.global_.offwidth)
            model.vis.global_.offheight = max(setup.height, model.vis.global_.offheight)
        try:
            self.renderer = mujoco.Renderer(model, setup.height, setup.width)
        except Exception as exc:  # no OpenGL: one line, the run goes on without cameras
            raise ConfigError(
                f"cannot render cameras ({type(exc).__name__}: {exc}); try MUJOCO_GL=egl"
            ) from None

    def render(self, qpos: np.ndarray) -> dict[str, np.ndarray]:
        """Every camera's image of the scene posed at ``qpos`` (the model's full qpos)."""
        self.data.qpos[:] = qpos
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_camlight(self.model, self.data)
        out = {}
        for name in self.setup.names:
            self.renderer.update_scene(self.data, camera=MODEL_PREFIX + name)
            out[name] = self.renderer.render().copy()
        return out

    def close(self) -> None:
        self.renderer.close()
