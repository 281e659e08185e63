"""The 3D view: the follower solid, the recorded leader and the editor as translucent ghosts.

All three arms are drawn at the same base pose (the follower's), so a difference of pose reads
at a glance. Each link of an arm is a frame holding its shapes as batched meshes (boxes,
cylinders); the frames' poses are set from :class:`ArmKinematics` (pose messages, which the
page applies in the frame it receives them); an arm whose angles did not change sends nothing,
and of one that moved only the links that moved. The world of the
task (desk, racks, tube) is drawn from the follower's MuJoCo model when one is given: static
geoms once, free bodies (the tube) moved by :meth:`ConsoleScene.set_body_pose`. A transform
control at the hand of the leader (Record) or the editor (ReTouch) is the operator's drag handle.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

import mujoco
import numpy as np
import viser

from retouch_console.robot.config import RobotConfig
from retouch_console.ui import theme
from retouch_console.ui.arm_geometry import (
    BOX,
    CYLINDER,
    SPHERE,
    ArmKinematics,
    unit_box,
    unit_cylinder,
    unit_sphere,
)

UNITS = ("follower", "leader", "editor")
WORLD_MATERIAL = "toon3"
BASE_NODE = "/arm_base"
HANDLE_NODE = f"{BASE_NODE}/hand_handle"

#: A drag callback: (position (3,) [m], wxyz (4,), client id, phase) in the arm's base frame;
#: phase is "start", "update" or "end" of the drag.
HandleCallback = Callable[[np.ndarray, np.ndarray, int | None, str], None]


def ghost_colors(dark: np.ndarray, rgb: tuple[int, int, int]) -> np.ndarray:
    """One colour per shape for a ghost arm: ``rgb``, its dark parts shaded. (N, 3) uint8."""
    base = np.array(rgb, dtype=float)
    shade = np.where(dark, theme.GHOST_DARK_SHADE, 1.0)[:, None]
    return np.clip(np.round(base * shade), 0, 255).astype(np.uint8)


def world_shape(geom_type: int, size: np.ndarray) -> tuple[str, np.ndarray] | None:
    """A MuJoCo geom as (unit mesh kind, per-axis scale [m]) for drawing, or None (not drawn).

    A capsule is drawn as its cylinder. A plane is not drawn: the console's ground grid is the
    floor, and drawing both would shade every floor pixel twice.
    """
    if geom_type == mujoco.mjtGeom.mjGEOM_BOX:
        return BOX, 2.0 * np.asarray(size, dtype=float)
    if geom_type in (mujoco.mjtGeom.mjGEOM_CYLINDER, mujoco.mjtGeom.mjGEOM_CAPSULE):
        return CYLINDER, np.array([size[0], size[0], 2.0 * size[1]])
    if geom_type == mujoco.mjtGeom.mjGEOM_SPHERE:
        return SPHERE, np.full(3, float(size[0]))
    return None  # a plane is the floor, which the ground grid draws; meshes are not drawn


class ArmView:
    """One drawn arm under ``/arm_base/<unit>``: a frame per link holding its batched shapes."""

    def __init__(
        self, scene: viser.SceneApi, kin: ArmKinematics, unit: str, rgb: tuple[int, int, int] | None
    ) -> None:
        self.unit = unit
        self.kin = kin
        self.angles: np.ndarray | None = None
        meshes = {BOX: unit_box(), CYLINDER: unit_cylinder()}
        self.root = scene.add_frame(f"{BASE_NODE}/{unit}", show_axes=False)
        positions, wxyzs = kin.link_poses(np.zeros(kin.config.n_joints))
        self._sent = (positions, wxyzs)
        self.frames = []
        for k, link in enumerate(kin.links):
            node = f"{BASE_NODE}/{unit}/{link.name}"
            self.frames.append(scene.add_frame(node, show_axes=False, position=positions[k], wxyz=wxyzs[k]))
            for kind, shapes in link.shapes.items():
                vertices, faces = meshes[kind]
                scene.add_batched_meshes_simple(
                    f"{node}/{kind}",
                    vertices,
                    faces,
                    batched_wxyzs=shapes.wxyzs,
                    batched_positions=shapes.positions,
                    batched_scales=shapes.scales,
                    batched_colors=shapes.colors if rgb is None else ghost_colors(shapes.dark, rgb),
                    opacity=None if rgb is None else theme.GHOST_OPACITY,
                    flat_shading=kind == BOX,
                    cast_shadow=False,
                    receive_shadow=False,
                    lod="off",
                )

    def set_angles(self, angles: np.ndarray) -> bool:
        """Pose the arm at joint angles [rad]; False (nothing sent) when they did not change.

        Only the links that moved are sent (two small pose messages each)."""
        angles = np.asarray(angles, dtype=float)
        if self.angles is not None and np.array_equal(angles, self.angles):
            return False
        positions, wxyzs = self.kin.link_poses(angles)
        sent_positions, sent_wxyzs = self._sent
        for k, frame in enumerate(self.frames):
            if not np.array_equal(positions[k], sent_positions[k]):
                frame.position = positions[k]
            if not np.array_equal(wxyzs[k], sent_wxyzs[k]):
                frame.wxyz = wxyzs[k]
        self._sent = (positions, wxyzs)
        self.angles = angles.copy()
        return True

    @property
    def visible(self) -> bool:
        return self.root.visible

    @visible.setter
    def visible(self, visible: bool) -> None:
        self.root.visible = visible


class ConsoleScene:
    """The console's 3D scene; every method may be called from any thread.

    ``base_position`` [m] and ``base_wxyz`` place the follower's base in the world; the leader
    and editor ghosts are overlaid there too.
    """

    def __init__(
        self,
        server: viser.ViserServer,
        config: RobotConfig,
        *,
        base_position: tuple[float, float, float] = (0.0, 0.0, 0.0),
        base_wxyz: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
    ) -> None:
        self.server = server
        self.config = config
        self.scene = server.scene
        self._lock = threading.Lock()
        self.updates = 0  # arm poses sent (one per arm that changed), for the benchmark
        self.kin = ArmKinematics(config)
        self.scene.set_up_direction("+z")
        # No shadow maps and no environment map (image-based lighting): a browser without a GPU
        # (software WebGL) spends most of a frame on them (measured: the page applied 2 states/s
        # with viser's default environment map, 11/s without), and the console must stay
        # responsive on a laptop beside the robot. Direct lights only.
        self.scene.configure_environment_map(None)
        self.scene.configure_default_lights(cast_shadow=False)
        # What the environment map gave for free: light from every side (one term per pixel).
        self.scene.add_light_hemisphere(
            "/fill_light",
            sky_color=(255, 255, 255),
            ground_color=(100, 100, 100),
            intensity=0.6,
            position=(0.0, 0.0, 1.0),  # the sky's direction: up
        )
        self.scene.add_grid(
            "/ground", width=2.0, height=2.0, cell_size=0.1, section_size=0.5, shadow_opacity=0.0
        )
        self.base = self.scene.add_frame(
            BASE_NODE, show_axes=False, position=tuple(base_position), wxyz=tuple(base_wxyz)
        )
        colours = {"follower": None, "leader": theme.LEADER_RGB, "editor": theme.EDITOR_RGB}
        self.arms = {unit: ArmView(self.scene, self.kin, unit, colours[unit]) for unit in UNITS}
        self.bodies: dict[str, viser.FrameHandle] = {}
        self.handle_unit: str | None = None
        self._handle_callbacks: list[HandleCallback] = []
        self.handle = self.scene.add_transform_controls(
            HANDLE_NODE, scale=0.12, line_width=3.0, depth_test=False, visible=False
        )
        self.handle.on_update(self._on_handle)

    # ----------------------------------------------------------------------------- arms
    def set_arm(self, unit: str, angles: np.ndarray | None) -> None:
        """Pose one arm at joint angles [rad]; None leaves it where it is."""
        if angles is None:
            return
        with self._lock:
            if self.arms[unit].set_angles(angles):
                self.updates += 1

    def add_ghost(self, unit: str, rgb: tuple[int, int, int]) -> None:
        """Add one more translucent arm ``unit`` in colour ``rgb`` (a compared recording)."""
        with self._lock:
            self.arms[unit] = ArmView(self.scene, self.kin, unit, rgb)

    def set_visible(self, unit: str, visible: bool) -> None:
        """Show or hide one arm."""
        with self._lock:
            self.arms[unit].visible = visible

    # ------------------------------------------------------------------------- the handle
    def on_handle_move(self, callback: HandleCallback) -> None:
        """Call ``callback(position, wxyz, client_id, phase)`` whenever the operator drags the handle."""
        self._handle_callbacks.append(callback)

    def show_handle(self, unit: str | None, angles: np.ndarray | None = None) -> None:
        """Put the drag handle at ``unit``'s hand at joint ``angles`` [rad] (default: as drawn),
        or hide it (``unit`` None)."""
        with self._lock:
            self.handle_unit = unit
            if unit is None:
                self.handle.visible = False
                return
            if angles is None:
                angles = self.arms[unit].angles
            if angles is None:
                angles = np.zeros(self.config.n_joints)
            position, wxyz = self.kin.hand_pose(angles)
            self.handle.position = position
            self.handle.wxyz = wxyz
            self.handle.visible = True

    def move_handle(
        self, position: np.ndarray, wxyz: np.ndarray, client_id: int | None = None, phase: str = "update"
    ) -> None:
        """Move the handle as a drag would (base frame, [m]); runs the drag callbacks."""
        self.handle.position = np.asarray(position, dtype=float)
        self.handle.wxyz = np.asarray(wxyz, dtype=float)
        for callback in self._handle_callbacks:
            callback(self.handle.position.copy(), self.handle.wxyz.copy(), client_id, phase)

    def follow_hand(self, angles: np.ndarray) -> None:
        """Keep the (undragged) handle at the hand of the arm at joint ``angles`` [rad]."""
        position, wxyz = self.kin.hand_pose(angles)
        with self._lock:
            if not np.allclose(position, self.handle.position, atol=2e-4):
                self.handle.position = position
                self.handle.wxyz = wxyz

    def _on_handle(self, event: viser.TransformControlsEvent) -> None:
        for callback in self._handle_callbacks:
            callback(event.target.position.copy(), event.target.wxyz.copy(), event.client_id, event.phase)

    # ---------------------------------------------------------------------------- the world
    def add_world(self, model: mujoco.MjModel, data: mujoco.MjData, skip_bodies: set[int]) -> None:
        """Draw a MuJoCo world: geoms of static bodies once, each free body as a movable frame.

        ``skip_bodies`` are the ids of bodies drawn otherwise (the follower arm's links).
        Poses come from ``data`` (after a forward pass); world coordinates. Each body's geoms
        of one shape and opacity are one batched mesh: a rack of 158 boxes is one draw call
        and one scene node (as separate nodes they cost a software renderer most of a frame).
        """
        for body in range(model.nbody):
            if body in skip_bodies:
                continue
            free = model.body_jntnum[body] == 1 and (
                model.jnt_type[model.body_jntadr[body]] == mujoco.mjtJoint.mjJNT_FREE
            )
            if not free and body != 0 and model.body_weldid[body] != 0:
                continue  # part of an articulated body we do not draw
            geoms = [g for g in range(model.ngeom) if model.geom_bodyid[g] == body]
            if not geoms:
                continue
            name = model.body(body).name or f"body{body}"
            node = f"/world/{name}"
            frame = self.scene.add_frame(
                node, show_axes=False, position=data.xpos[body], wxyz=data.xquat[body]
            )
            if free:
                self.bodies[name] = frame
            self._add_geoms(node, model, geoms)

    def _add_geoms(self, node: str, model: mujoco.MjModel, geoms: list[int]) -> None:
        """One batched mesh per (shape, opacity) of ``geoms``, in their body's frame."""
        groups: dict[tuple[str, float | None], list[tuple[int, np.ndarray, tuple[int, int, int]]]] = {}
        for g in geoms:
            rgba = model.geom_rgba[g]
            if model.geom_matid[g] >= 0:
                rgba = model.mat_rgba[model.geom_matid[g]]
            if rgba[3] == 0.0:
                continue
            shape = world_shape(int(model.geom_type[g]), model.geom_size[g])
            if shape is None:
                continue
            kind, scale = shape
            opacity = None if rgba[3] >= 1.0 else float(rgba[3])
            color = tuple(int(round(c * 255)) for c in rgba[:3])
            groups.setdefault((kind, opacity), []).append((g, scale, color))
        meshes = {BOX: unit_box(), CYLINDER: unit_cylinder(), SPHERE: unit_sphere()}
        for k, ((kind, opacity), items) in enumerate(groups.items()):
            ids = [g for g, _, _ in items]
            vertices, faces = meshes[kind]
            # No shadows from the world: a software renderer (headless browsers) pays dearly for them.
            self.scene.add_batched_meshes_simple(
                f"{node}/{kind}{k}",
                vertices,
                faces,
                batched_wxyzs=model.geom_quat[ids],
                batched_positions=model.geom_pos[ids],
                batched_scales=np.array([scale for _, scale, _ in items]),
                batched_colors=np.array([color for _, _, color in items], dtype=np.uint8),
                opacity=opacity,
                flat_shading=kind == BOX,
                # Toon shading for the furniture: it covers most of the view, and a software
                # renderer spends most of a frame shading its pixels (physically based shading
                # costs about a third more there); the arms keep the standard material.
                material=WORLD_MATERIAL,
                cast_shadow=False,
                receive_shadow=False,
                lod="off",
            )

    def set_body_pose(self, name: str, position: np.ndarray, wxyz: np.ndarray) -> None:
        """Move a free body of the world (world frame, [m]); a body at rest sends nothing."""
        frame = self.bodies.get(name)
        if frame is None:
            return
        if not np.array_equal(frame.position, position):
            frame.position = position
        if not np.array_equal(frame.wxyz, wxyz):
            frame.wxyz = wxyz
