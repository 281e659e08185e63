"""The robot description, generated from ``robot.toml``: a URDF and a MuJoCo model.

Both come from the same :class:`RobotConfig`, so their kinematics and inertials cannot drift
apart (a test checks forward kinematics agree). The URDF is also written to
``robots/<name>/<name>.urdf`` for other tools; ``retouch-console describe --write`` regenerates
it, and a test fails when the file on disk is stale.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.config import GeometryConfig, JointConfig, LinkConfig, RobotConfig

if TYPE_CHECKING:
    import yourdfpy

# Collision masks: the arm collides with the world but not with itself (its simple shapes
# overlap at the joints); world objects collide with the arm and with each other.
ARM_CONTYPE, ARM_CONAFFINITY = 2, 1
WORLD_CONTYPE, WORLD_CONAFFINITY = 1, 3

#: A follower's scene: config -> an MjSpec with the arm inside under :func:`build_arm_spec`'s
#: names. Module-level builders are picklable, so one crosses into the loop's process as it is.
SceneBuilder = Callable[[RobotConfig], mujoco.MjSpec]


def rpy_to_quat(rpy: tuple[float, float, float]) -> np.ndarray:
    """URDF roll-pitch-yaw (fixed axes X, Y, Z) [rad] to a MuJoCo quaternion (w, x, y, z)."""
    r, p, y = (0.5 * a for a in rpy)
    cr, sr, cp, sp, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ]
    )


def _children(config: RobotConfig) -> dict[str, list[tuple[LinkConfig, JointConfig | None]]]:
    """Parent link name -> its child links, each with the joint that moves it (None if fixed)."""
    links = {link.name: link for link in config.links}
    tree: dict[str, list[tuple[LinkConfig, JointConfig | None]]] = {n: [] for n in links}
    for link in config.links:
        if link.fixed_parent is not None:
            tree[link.fixed_parent].append((link, None))
    for joint in config.all_joints:
        tree[joint.parent].append((links[joint.child], joint))
    return tree


# ------------------------------------------------------------------------------------- URDF


def _fmt(values) -> str:
    return " ".join(f"{v:.9g}" for v in values)


def _urdf_geometry(g: GeometryConfig) -> str:
    if g.shape == "box":
        return f'<box size="{_fmt(g.size)}"/>'
    return f'<cylinder radius="{g.radius:.9g}" length="{g.length:.9g}"/>'


def urdf_string(config: RobotConfig) -> str:
    """The robot as URDF text (primitive shapes, materials named after robot.toml's colors)."""
    out = [
        '<?xml version="1.0"?>',
        "<!-- Generated from robot.toml by retouch_console.robot.description. Do not edit. -->",
        f'<robot name="{config.name}">',
    ]
    for color, rgba in config.colors.items():
        out.append(f'  <material name="{color}"><color rgba="{_fmt(rgba)}"/></material>')
    for link in config.links:
        out.append(f'  <link name="{link.name}">')
        if link.mass > 0:
            ixx, iyy, izz, ixy, ixz, iyz = link.inertia
            out += [
                "    <inertial>",
                f'      <origin xyz="{_fmt(link.com)}" rpy="0 0 0"/>',
                f'      <mass value="{link.mass:.9g}"/>',
                f'      <inertia ixx="{ixx:.9g}" ixy="{ixy:.9g}" ixz="{ixz:.9g}" '
                f'iyy="{iyy:.9g}" iyz="{iyz:.9g}" izz="{izz:.9g}"/>',
                "    </inertial>",
            ]
        for g in link.geometry:
            origin = f'<origin xyz="{_fmt(g.xyz)}" rpy="{_fmt(g.rpy)}"/>'
            geom = f"<geometry>{_urdf_geometry(g)}</geometry>"
            out.append(f'    <visual>{origin}{geom}<material name="{g.color}"/></visual>')
            out.append(f"    <collision>{origin}{geom}</collision>")
        out.append("  </link>")
    for link in config.links:
        if link.fixed_parent is not None:
            out += [
                f'  <joint name="{link.name}_mount" type="fixed">',
                f'    <parent link="{link.fixed_parent}"/><child link="{link.name}"/>',
                f'    <origin xyz="{_fmt(link.fixed_origin)}" rpy="0 0 0"/>',
                "  </joint>",
            ]
    for j in config.all_joints:
        out += [
            f'  <joint name="{j.name}" type="revolute">',
            f'    <parent link="{j.parent}"/><child link="{j.child}"/>',
            f'    <origin xyz="{_fmt(j.origin)}" rpy="0 0 0"/>',
            f'    <axis xyz="{_fmt(j.axis)}"/>',
            f'    <limit lower="{j.lower:.9g}" upper="{j.upper:.9g}" '
            f'effort="{j.effort:.9g}" velocity="{j.velocity:.9g}"/>',
            f'    <dynamics damping="{j.sim.damping:.9g}" friction="{j.sim.frictionloss:.9g}"/>',
        ]
        if j.mimic is not None:
            out.append(
                f"    <mimic joint={quoteattr(j.mimic.joint)} "
                f'multiplier="{j.mimic.multiplier:.9g}" offset="{j.mimic.offset:.9g}"/>'
            )
        out.append("  </joint>")
    out.append("</robot>")
    return "\n".join(out) + "\n"


def load_urdf(config: RobotConfig) -> yourdfpy.URDF:
    """The robot's URDF file parsed by yourdfpy; a missing or broken file is a one-line error.
    yourdfpy (and trimesh under it: 0.6 s) is imported here, not with the module: a simulation
    or a trial never reads the URDF."""
    import yourdfpy

    path = config.urdf_path
    if not path.is_file():
        raise ConfigError(f"{path}: file not found (run 'retouch-console describe --write')")
    try:
        urdf = yourdfpy.URDF.load(str(path))
    except Exception as exc:  # yourdfpy raises lxml, KeyError, ValueError... for a bad file
        reason = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise ConfigError(f"{path}: not a valid URDF ({reason})") from None
    if urdf.actuated_joint_names != config.joint_names:
        raise ConfigError(f"{path}: joints {urdf.actuated_joint_names} differ from robot.toml's")
    return urdf


def write_urdf(config: RobotConfig) -> None:
    """Regenerate ``robots/<name>/<name>.urdf`` from robot.toml."""
    config.urdf_path.write_text(urdf_string(config))


# ----------------------------------------------------------------------------------- MuJoCo


def _add_geom(body: mujoco.MjsBody, g: GeometryConfig, name: str) -> None:
    if g.shape == "box":
        kind, size = mujoco.mjtGeom.mjGEOM_BOX, [s / 2 for s in g.size]
    else:
        kind, size = mujoco.mjtGeom.mjGEOM_CYLINDER, [g.radius, g.length / 2, 0.0]
    body.add_geom(
        name=name,
        type=kind,
        size=size,
        pos=list(g.xyz),
        quat=list(rpy_to_quat(g.rpy)),
        rgba=list(g.rgba),
        contype=ARM_CONTYPE,
        conaffinity=ARM_CONAFFINITY,
        group=1 if g.color == "white" else 2,
    )


def build_arm_spec(config: RobotConfig) -> mujoco.MjSpec:
    """A MuJoCo spec of the bare arm, its base at the world origin, nothing else in the world.

    Torque actuators (motor, gear 1, N·m) on the controlled joints, named after them, limited to
    :attr:`RobotConfig.torque_limit`; the mimic joint coupled by an equality constraint; joint
    limits, damping, armature and frictionloss from robot.toml; a site at the hand link's origin
    named ``hand``. Scenes attach this spec (tasks add a desk, racks, a tube).
    """
    spec = mujoco.MjSpec()
    spec.modelname = config.name
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    # Inertials come from robot.toml only; geometry must not add mass (the plate has none).
    spec.compiler.inertiafromgeom = mujoco.mjtInertiaFromGeom.mjINERTIAFROMGEOM_FALSE
    spec.option.timestep = config.simulation.timestep
    spec.option.gravity = [0.0, 0.0, -config.control.gravity]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    tree = _children(config)
    links = {link.name: link for link in config.links}

    def add(parent: mujoco.MjsBody, link: LinkConfig, joint: JointConfig | None) -> None:
        pos = link.fixed_origin if joint is None else joint.origin
        body = parent.add_body(name=link.name, pos=list(pos))
        if link.mass > 0:
            body.explicitinertial = True
            body.mass = link.mass
            body.ipos = list(link.com)
            body.fullinertia = list(link.inertia)
        if joint is not None:
            body.add_joint(
                name=joint.name,
                type=mujoco.mjtJoint.mjJNT_HINGE,
                axis=list(joint.axis),
                range=[joint.lower, joint.upper],
                limited=mujoco.mjtLimited.mjLIMITED_TRUE,
                damping=joint.sim.damping,
                armature=joint.sim.armature,
                frictionloss=joint.sim.frictionloss,
            )
        for k, g in enumerate(link.geometry):
            _add_geom(body, g, f"{link.name}_geom{k}")
        if link.name == config.hand_link:
            body.add_site(name="hand", pos=[0.0, 0.0, 0.0], size=[0.005, 0.0, 0.0])
        for child, child_joint in tree[link.name]:
            add(body, child, child_joint)

    root = links[config.base_link]
    base = spec.worldbody.add_body(name=root.name, pos=[0.0, 0.0, 0.0])
    for child, child_joint in tree[root.name]:
        add(base, child, child_joint)

    limits = config.torque_limit
    for joint, limit in zip(config.joints, limits):
        act = spec.add_actuator(name=joint.name, target=joint.name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gainprm[0] = 1.0
        act.ctrlrange = [-limit, limit]
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for joint in config.all_joints:
        if joint.mimic is not None:
            eq = spec.add_equality(
                name=f"{joint.name}_mimic",
                type=mujoco.mjtEq.mjEQ_JOINT,
                name1=joint.name,
                name2=joint.mimic.joint,
                objtype=mujoco.mjtObj.mjOBJ_JOINT,
            )
            eq.data[:5] = [joint.mimic.offset, joint.mimic.multiplier, 0.0, 0.0, 0.0]
    return spec


def arm_model(config: RobotConfig) -> mujoco.MjModel:
    """The compiled bare-arm model (see :func:`build_arm_spec`)."""
    return build_arm_spec(config).compile()


def showcase_spec(config: RobotConfig) -> mujoco.MjSpec:
    """The arm on a desk-coloured floor, lit, for pictures and the headless demo."""
    spec = build_arm_spec(config)
    spec.visual.global_.offwidth, spec.visual.global_.offheight = 1280, 960
    spec.add_texture(
        name="sky",
        type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
        builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
        rgb1=[0.85, 0.88, 0.92],
        rgb2=[0.45, 0.5, 0.58],
        width=256,
        height=256,
    )
    spec.worldbody.add_geom(
        name="floor",
        type=mujoco.mjtGeom.mjGEOM_PLANE,
        size=[1.0, 1.0, 0.01],
        rgba=[0.62, 0.55, 0.46, 1.0],
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
    )
    spec.worldbody.add_light(pos=[0.6, -0.6, 1.6], dir=[-0.4, 0.4, -1.0], diffuse=[0.8, 0.8, 0.8])
    spec.worldbody.add_light(pos=[-0.5, 0.4, 1.2], dir=[0.3, -0.3, -1.0], diffuse=[0.35, 0.35, 0.35])
    return spec
