"""The arm's shapes and where they are for given joint angles, for drawing (not for control).

The console draws each link of an arm as a frame whose pose follows the joint angles, holding
that link's shapes (unit boxes and cylinders, one instance per shape of robot.toml, fixed in
the link) as batched meshes. A pose update is then one small pose message per link that
moved, which the page applies in the frame it takes the message in (a batched mesh's instance
poses go through the page's component tree and show one frame later). Poses come from MuJoCo's
forward kinematics of the bare arm (``mj_kinematics``: about a microsecond per pose on this
model, against milliseconds for URDF kinematics in Python), in the arm's own base frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import arm_model

BOX, CYLINDER, SPHERE = "box", "cylinder", "sphere"


@dataclass(frozen=True)
class ShapeSet:
    """All shapes of one kind: geom ids in the bare-arm model, per-instance scales [m], colours."""

    kind: str
    geom_ids: np.ndarray
    scales: np.ndarray
    colors: np.ndarray
    dark: np.ndarray


@dataclass(frozen=True)
class LinkShapes:
    """One link's shapes of one kind, in the link's (MuJoCo body's) frame: positions (N, 3) [m],
    orientations wxyz (N, 4), per-instance scales (N, 3) [m], colours (N, 3) uint8, dark parts."""

    positions: np.ndarray
    wxyzs: np.ndarray
    scales: np.ndarray
    colors: np.ndarray
    dark: np.ndarray


@dataclass(frozen=True)
class Link:
    """A drawn link: its body id in the bare-arm model, name, and shapes by kind."""

    body: int
    name: str
    shapes: dict[str, LinkShapes]


def unit_box() -> tuple[np.ndarray, np.ndarray]:
    """A cube of side 1 m centred at the origin: vertices (24, 3), faces (12, 3).

    Each face has its own four vertices so flat normals stay crisp under smooth shading.
    """
    vertices, faces = [], []
    for axis in range(3):
        for sign in (-0.5, 0.5):
            u, v = [a for a in range(3) if a != axis]
            base = len(vertices)
            for du, dv in ((-0.5, -0.5), (0.5, -0.5), (0.5, 0.5), (-0.5, 0.5)):
                p = [0.0, 0.0, 0.0]
                p[axis], p[u], p[v] = sign, du, dv
                vertices.append(p)
            # Wind each face counter-clockwise seen from outside (normal along the face's axis).
            a, b, c = (np.array(vertices[base + k]) for k in (0, 1, 2))
            outward = np.cross(b - a, c - a)[axis] * sign > 0
            quad = [(0, 1, 2), (0, 2, 3)] if outward else [(0, 2, 1), (0, 3, 2)]
            faces += [(base + i, base + j, base + k) for i, j, k in quad]
    return np.array(vertices, dtype=np.float32), np.array(faces, dtype=np.uint32)


def unit_cylinder(segments: int = 24) -> tuple[np.ndarray, np.ndarray]:
    """A cylinder of radius 1 m and length 1 m along z, centred: vertices, faces (F, 3)."""
    angles = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=1)
    side_bottom = np.column_stack([ring, np.full(segments, -0.5)])
    side_top = np.column_stack([ring, np.full(segments, 0.5)])
    cap_bottom, cap_top = side_bottom.copy(), side_top.copy()
    centres = np.array([[0.0, 0.0, -0.5], [0.0, 0.0, 0.5]])
    vertices = np.concatenate([side_bottom, side_top, cap_bottom, cap_top, centres])
    n = segments
    faces = []
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, n + j), (i, n + j, n + i)]
        faces += [(4 * n, 2 * n + j, 2 * n + i), (4 * n + 1, 3 * n + i, 3 * n + j)]
    return vertices.astype(np.float32), np.array(faces, dtype=np.uint32)


def unit_sphere(segments: int = 16, rings: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """A sphere of radius 1 m centred at the origin (latitude-longitude): vertices, faces (F, 3)."""
    polar = np.linspace(0.0, np.pi, rings + 1)[1:-1]
    azimuth = np.linspace(0.0, 2.0 * np.pi, segments, endpoint=False)
    ring_points = [
        np.column_stack(
            [np.sin(p) * np.cos(azimuth), np.sin(p) * np.sin(azimuth), np.full(segments, np.cos(p))]
        )
        for p in polar
    ]
    vertices = np.concatenate([[[0.0, 0.0, 1.0]], *ring_points, [[0.0, 0.0, -1.0]]])
    top, bottom = 0, len(vertices) - 1
    faces = []
    for i in range(segments):
        j = (i + 1) % segments
        faces.append((top, 1 + i, 1 + j))
        for r in range(rings - 2):
            a, b = 1 + r * segments, 1 + (r + 1) * segments
            faces += [(a + i, b + i, b + j), (a + i, b + j, a + j)]
        last = 1 + (rings - 2) * segments
        faces.append((bottom, last + j, last + i))
    return vertices.astype(np.float32), np.array(faces, dtype=np.uint32)


class ArmKinematics:
    """Forward kinematics of the bare arm for drawing: joint angles -> shape and hand poses.

    Angles are the robot's 8 controlled joints [rad] in robot.toml's order; a mimic joint
    (finger B) follows its source. Poses are in the arm's base frame: positions [m], wxyz.
    """

    def __init__(self, config: RobotConfig) -> None:
        self.config = config
        self.model = arm_model(config)
        self.data = mujoco.MjData(self.model)
        self._qpos = np.array([self.model.joint(n).qposadr[0] for n in config.joint_names])
        # (qpos address of the follower, address of its source, multiplier, offset)
        self._mimic = [
            (
                self.model.joint(j.name).qposadr[0],
                self.model.joint(j.mimic.joint).qposadr[0],
                j.mimic.multiplier,
                j.mimic.offset,
            )
            for j in config.all_joints
            if j.mimic is not None
        ]
        self.hand_site = self.model.site("hand").id
        self.shapes = {kind: self._shape_set(kind) for kind in (BOX, CYLINDER)}
        self.links = self._links()
        self._bodies = np.array([link.body for link in self.links], dtype=int)
        self._quat = np.zeros(4)

    def _shape_set(self, kind: str) -> ShapeSet:
        m = self.model
        want = mujoco.mjtGeom.mjGEOM_BOX if kind == BOX else mujoco.mjtGeom.mjGEOM_CYLINDER
        ids = np.array([g for g in range(m.ngeom) if m.geom_type[g] == want], dtype=int)
        size = m.geom_size[ids]
        if kind == BOX:
            scales = 2.0 * size
        else:
            scales = np.column_stack([size[:, 0], size[:, 0], 2.0 * size[:, 1]])
        rgba = m.geom_rgba[ids]
        # robot.toml's dark parts are the darker of its two colours; ghosts shade them.
        dark = rgba[:, :3].mean(axis=1) < 0.5
        colors = np.clip(np.round(rgba[:, :3] * 255.0), 0, 255).astype(np.uint8)
        return ShapeSet(kind, ids, scales, colors, dark)

    def _links(self) -> tuple[Link, ...]:
        """The bodies that carry shapes, each with its shapes grouped by kind (body frame)."""
        m = self.model
        links = []
        for body in range(1, m.nbody):
            shapes = {}
            for kind, shape_set in self.shapes.items():
                mine = m.geom_bodyid[shape_set.geom_ids] == body
                if not mine.any():
                    continue
                ids = shape_set.geom_ids[mine]
                shapes[kind] = LinkShapes(
                    positions=m.geom_pos[ids].copy(),
                    wxyzs=m.geom_quat[ids].copy(),
                    scales=shape_set.scales[mine],
                    colors=shape_set.colors[mine],
                    dark=shape_set.dark[mine],
                )
            if shapes:
                links.append(Link(body, m.body(body).name, shapes))
        return tuple(links)

    def link_poses(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every drawn link's frame: positions (L, 3) [m] and orientations wxyz (L, 4), base frame."""
        self._pose(angles)
        return self.data.xpos[self._bodies].copy(), self.data.xquat[self._bodies].copy()

    def _pose(self, angles: np.ndarray) -> None:
        angles = np.asarray(angles, dtype=float)
        if angles.shape != (self.config.n_joints,) or not np.all(np.isfinite(angles)):
            raise ValueError(f"angles must be {self.config.n_joints} finite numbers, got {angles!r}")
        self.data.qpos[self._qpos] = angles
        for adr, source, multiplier, offset in self._mimic:
            self.data.qpos[adr] = multiplier * self.data.qpos[source] + offset
        mujoco.mj_kinematics(self.model, self.data)

    def shape_poses(self, angles: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Per shape kind: positions (N, 3) [m] and orientations wxyz (N, 4) in the base frame."""
        self._pose(angles)
        out = {}
        for kind, shapes in self.shapes.items():
            positions = self.data.geom_xpos[shapes.geom_ids].copy()
            mats = self.data.geom_xmat[shapes.geom_ids]
            wxyzs = np.empty((len(shapes.geom_ids), 4))
            for k, mat in enumerate(mats):
                mujoco.mju_mat2Quat(self._quat, mat)
                wxyzs[k] = self._quat
            out[kind] = (positions, wxyzs)
        return out

    def hand_pose(self, angles: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The hand link's origin: position (3,) [m] and orientation wxyz (4,), base frame."""
        self._pose(angles)
        mujoco.mju_mat2Quat(self._quat, self.data.site_xmat[self.hand_site])
        return self.data.site_xpos[self.hand_site].copy(), self._quat.copy()
