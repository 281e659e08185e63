"""The follower's scene as an MjSpec: the arm on a desk, two racks fixed to it, a test tube.

The arm is the one :func:`build_arm_spec` makes (same names, no prefix), its base moved to the
task's base pose. The tube is a free body: the arm grasps it by friction with its own fingers
(no weld, no attaching constraint). Racks are static bodies whose round holes are regular
polygons of thin wall boxes (analytic box–capsule contacts, which are exact and cheap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.backend.tasks.task_config import TubeTask
from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import WORLD_CONAFFINITY, WORLD_CONTYPE, build_arm_spec

TUBE_BODY = "tube"
RACK_RGBA = [0.55, 0.72, 0.86, 1.0]
TUBE_RGBA = [0.95, 0.95, 0.90, 0.85]
DESK_RGBA = [0.62, 0.55, 0.46, 1.0]


@dataclass(frozen=True)
class SceneVariation:
    """One trial's physical randomization: rack A and tube moved by ``tube_offset`` (x, y) [m];
    every friction coefficient multiplied by ``friction_scale`` [-]."""

    tube_offset: tuple[float, float] = (0.0, 0.0)
    friction_scale: float = 1.0


def _yaw_quat(yaw: float) -> list[float]:
    return [math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0)]


def _wall_quat(yaw: float, tilt: float) -> list[float]:
    """Yaw [rad] about z, then a tilt [rad] about the box's own y (a chamfer's slope)."""
    out = np.zeros(4)
    mujoco.mju_mulQuat(
        out, np.array(_yaw_quat(yaw)), np.array([math.cos(tilt / 2), 0.0, math.sin(tilt / 2), 0.0])
    )
    return out.tolist()


def _stiff(task: TubeTask) -> dict:
    c = task.contact
    return dict(solref=list(c["solref"]), solimp=list(c["solimp"]), margin=float(c["margin"]))


def _box(body: mujoco.MjsBody, name: str, center, half, quat, friction, task: TubeTask) -> None:
    body.add_geom(
        name=name,
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=list(half),
        pos=list(center),
        quat=list(quat),
        rgba=RACK_RGBA,
        friction=list(friction),
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
        **_stiff(task),
    )


def _plate(
    body: mujoco.MjsBody,
    prefix: str,
    top: float,
    thickness: float,
    diameter: float,
    chamfer: float,
    task: TubeTask,
    friction,
) -> None:
    """A plate with a row of round holes of ``diameter`` along the body's x, top face at ``top``,
    each hole opened by a 45° ``chamfer`` deep at the top (a countersink that guides the tube
    in). Lengths [m]."""
    p, m, t = task.pitch, task.rack_margin, thickness
    zc, hz = top - t / 2.0, t / 2.0
    row = task.holes * p / 2.0
    flat = [1.0, 0.0, 0.0, 0.0]
    # Long strips in front of and behind the row, end strips beyond the outer cells.
    for sign, tag in ((1, "back"), (-1, "front")):
        _box(
            body,
            f"{prefix}_{tag}",
            [0.0, sign * (p / 2 + m / 2), zc],
            [row + m, m / 2, hz],
            flat,
            friction,
            task,
        )
    for sign, tag in ((1, "right"), (-1, "left")):
        _box(
            body, f"{prefix}_{tag}", [sign * (row + m / 2), 0.0, zc], [m / 2, p / 2, hz], flat, friction, task
        )
    # Each hole's cell (a square of side pitch) is walled by a regular polygon whose inner faces
    # lie at the hole radius (below the chamfer) and on a 45° cone (in the chamfer).
    n, a = task.hole_sides, diameter / 2.0
    wall = p / 2.0 - a
    half_len = (a + wall) * math.tan(math.pi / n)
    straight = t - chamfer
    slope_half = chamfer * math.sqrt(2.0) / 2.0
    if chamfer >= wall:
        raise ConfigError(f"rack plate '{prefix}': the chamfer is wider than the wall between holes")
    slope_depth = 0.5 * chamfer * math.sqrt(2.0)
    for k in range(task.holes):
        cx = (k - (task.holes - 1) / 2.0) * p
        for s in range(n):
            phi = 2.0 * math.pi * s / n
            u = np.array([math.cos(phi), math.sin(phi)])
            r = a + wall / 2.0
            z = top - t + straight / 2.0
            x, y = cx + r * u[0], r * u[1]
            _box(
                body,
                f"{prefix}_hole{k}_wall{s}",
                [x, y, z],
                [wall / 2, half_len, straight / 2],
                _yaw_quat(phi),
                friction,
                task,
            )
            if chamfer > 0.0:
                # Beyond the chamfer the wall rises to the plate's top.
                outer = wall - chamfer
                r_out = a + chamfer + outer / 2.0
                _box(
                    body,
                    f"{prefix}_hole{k}_rim{s}",
                    [cx + r_out * u[0], r_out * u[1], top - chamfer / 2.0],
                    [outer / 2.0, half_len, chamfer / 2.0],
                    _yaw_quat(phi),
                    friction,
                    task,
                )
                # The slope: a face from (a, top - chamfer) to (a + chamfer, top), box behind it.
                back = slope_depth / 2.0 / math.sqrt(2.0)
                r2, z2 = a + chamfer / 2.0 + back, top - chamfer / 2.0 - back
                _box(
                    body,
                    f"{prefix}_hole{k}_chamfer{s}",
                    [cx + r2 * u[0], r2 * u[1], z2],
                    [slope_depth / 2.0, half_len, slope_half],
                    _wall_quat(phi, math.pi / 4.0),
                    friction,
                    task,
                )
    # Corner squares: their inner corner stays 20 % clear of the hole's (chamfered) circle.
    outer = a + chamfer
    filler = max(0.8 * (p / 2.0 - outer / math.sqrt(2.0)), 0.0)
    for k in range(task.holes + 1):
        cx = (k - task.holes / 2.0) * p
        for sign in (1, -1):
            if filler > 0.0:
                name = f"{prefix}_corner{k}{'b' if sign > 0 else 'f'}"
                _box(body, name, [cx, sign * p / 2, zc], [filler, filler, hz], flat, friction, task)


def _rack(spec: mujoco.MjSpec, name: str, xy, yaw: float, task: TubeTask, friction) -> None:
    body = spec.worldbody.add_body(name=f"rack_{name}", pos=[xy[0], xy[1], 0.0], quat=_yaw_quat(yaw))
    top, base = task.rack_height, task.base_plate_thickness
    _plate(
        body,
        f"rack_{name}_top",
        top,
        task.plate_thickness,
        task.hole_diameter,
        task.top_chamfer,
        task,
        friction,
    )
    if base > 0.0:
        _plate(
            body, f"rack_{name}_base", base, base, task.base_hole_diameter, task.base_chamfer, task, friction
        )
    row = task.holes * task.pitch / 2.0 + task.rack_margin
    leg_h = (task.rack_height - task.plate_thickness - base) / 2.0
    for sign, tag in ((1, "right"), (-1, "left")):
        _box(
            body,
            f"rack_{name}_leg_{tag}",
            [sign * (row - task.leg_thickness / 2.0), 0.0, base + leg_h],
            [task.leg_thickness / 2.0, task.pitch / 2.0 + task.rack_margin, leg_h],
            [1.0, 0.0, 0.0, 0.0],
            friction,
            task,
        )


def tube_inertia(task: TubeTask) -> list[float]:
    """Diagonal inertia [kg·m²] about the tube's centre: a thin-walled tube of its mass."""
    m, r, length = task.tube_mass, task.tube_radius, task.tube_length
    axial = m * r * r
    transverse = m * (r * r / 2.0 + length * length / 12.0)
    return [transverse, transverse, axial]


def _scaled(values, scale: float) -> list[float]:
    return [v * scale for v in values]


def build_scene_spec(
    config: RobotConfig, task: TubeTask, variation: SceneVariation | None = None
) -> mujoco.MjSpec:
    """The follower's scene (see module doc) with ``variation`` applied; tube standing in its hole."""
    variation = variation or SceneVariation()
    if variation.friction_scale <= 0 or not all(math.isfinite(v) for v in variation.tube_offset):
        raise ConfigError("scene variation: friction_scale must be > 0 and the tube offset finite")
    spec = build_arm_spec(config)
    c = task.contact
    cones = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
    solvers = {"newton": mujoco.mjtSolver.mjSOL_NEWTON, "cg": mujoco.mjtSolver.mjSOL_CG}
    if c["cone"] not in cones or c["solver"] not in solvers:
        raise ConfigError(f"tube task: unknown cone '{c['cone']}' or solver '{c['solver']}'")
    spec.option.cone = cones[c["cone"]]
    spec.option.solver = solvers[c["solver"]]
    spec.option.impratio = float(c["impratio"])
    spec.option.iterations = int(c["iterations"])
    spec.option.ls_iterations = int(c["ls_iterations"])
    spec.option.noslip_iterations = int(c["noslip_iterations"])
    scale = variation.friction_scale

    base = spec.body(config.base_link)
    base.pos = list(task.base_pos)
    base.quat = _yaw_quat(task.base_yaw)
    # The fingers' grip surfaces.
    for link in ("gripper_finger_a", "gripper_finger_b"):
        for geom in spec.body(link).geoms:
            geom.friction = _scaled(c["finger_friction"], scale)
            geom.condim = int(c["condim"])
            geom.solref, geom.solimp = list(c["solref"]), list(c["solimp"])

    dx, dy, dz = task.desk_size
    spec.worldbody.add_geom(
        name="desk",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[dx / 2, dy / 2, dz / 2],
        pos=[task.desk_center_xy[0], task.desk_center_xy[1], -dz / 2],
        rgba=DESK_RGBA,
        friction=_scaled(task.desk_friction, scale),
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
        **_stiff(task),
    )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[3.0, 3.0, 0.01],
        pos=[0.0, 0.0, -task.floor_depth],
        rgba=[0.35, 0.35, 0.37, 1.0],
        friction=_scaled(task.desk_friction, scale),
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
    )
    offset = np.asarray(variation.tube_offset, dtype=float)
    for name, rack in task.racks.items():
        xy = np.asarray(rack.center_xy) + (offset if name == task.start_rack else 0.0)
        _rack(spec, name, xy, rack.yaw, task, _scaled(task.rack_friction, scale))

    start = task.start_xy() + offset
    tube = spec.worldbody.add_body(name=TUBE_BODY, pos=[start[0], start[1], task.tube_length / 2.0])
    tube.add_freejoint(name="tube_free")
    tube.explicitinertial = True
    tube.mass = task.tube_mass
    tube.inertia = tube_inertia(task)
    tube.add_geom(
        name="tube",
        type=mujoco.mjtGeom.mjGEOM_CAPSULE,
        size=[task.tube_radius, task.tube_length / 2.0 - task.tube_radius, 0.0],
        rgba=TUBE_RGBA,
        friction=_scaled(task.tube_friction, scale),
        condim=int(c["condim"]),
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
        **_stiff(task),
    )
    spec.worldbody.add_light(pos=[0.4, -0.6, 1.4], dir=[-0.2, 0.4, -1.0], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(pos=[-0.4, 0.5, 1.2], dir=[0.4, -0.3, -1.0], diffuse=[0.3, 0.3, 0.3])
    return spec
