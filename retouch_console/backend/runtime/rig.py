"""The rig: leader, follower and editor arms, and the operator's virtual hands.

The follower stands in a scene (a desk by default, the task's scene when given); the leader and
the editor are bare arms that touch nothing but the virtual hand. Every simulated arm starts at
the home pose ([runtime].home_deg in robot.toml). Any unit may instead be a real arm
(:class:`~retouch_console.backend.plants.hardware_arm.HardwareArm`): it stays where it is, has
no virtual hand, and a real follower has no simulated scene (no objects). The rig calls on every
arm only what :class:`~retouch_console.backend.plants.base.RigArm` declares.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.backend.plants.base import RigArm
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.backend.plants.sim_arm import SimArm, free_arm_timestep
from retouch_console.backend.plants.sim_camera import add_cameras
from retouch_console.backend.plants.virtual_hand import VirtualHand
from retouch_console.errors import ConfigError
from retouch_console.robot.cameras import CameraSetup
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import (
    WORLD_CONAFFINITY,
    WORLD_CONTYPE,
    SceneBuilder,
    build_arm_spec,
)


def home_pose(config: RobotConfig) -> np.ndarray:
    """The home pose [rad] (n_joints,) from [runtime].home_deg (checked by the loader)."""
    return config.runtime.home.copy()


def release_gripper(config: RobotConfig) -> float:
    """The gripper angle [rad] Home opens to before it moves the arm ([runtime].release_gripper_deg)."""
    return config.runtime.release_gripper


def desk_scene(config: RobotConfig) -> mujoco.MjSpec:
    """The default follower scene: the arm on a desk (its top at the arm's base, z = 0)."""
    spec = build_arm_spec(config)
    spec.worldbody.add_geom(
        name="desk",
        type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[0.6, 0.6, 0.02],
        pos=[0.2, 0.0, -0.02],
        rgba=[0.62, 0.55, 0.46, 1.0],
        contype=WORLD_CONTYPE,
        conaffinity=WORLD_CONAFFINITY,
    )
    return spec


@dataclass
class SimRig:
    """The units (simulated or real arms) and the virtual hands on the simulated leader and editor.

    objects: name -> body id of the free bodies in the follower's scene (the tube). home: the home
    pose [rad]; release: the gripper angle [rad] Home opens to before it moves the arms.
    """

    config: RobotConfig
    arms: dict[str, RigArm]
    hands: dict[str, VirtualHand]
    home: np.ndarray
    objects: dict[str, int]
    release: float

    @property
    def follower(self) -> RigArm:
        return self.arms["follower"]

    @property
    def simulated(self) -> bool:
        """Every unit is a simulated arm (nothing real moves; no clock to keep)."""
        return all(arm.simulated for arm in self.arms.values())

    @property
    def backends(self) -> dict[str, str]:
        """unit -> "simulation" or "hardware PORT"."""
        return {u: arm.backend for u, arm in self.arms.items()}

    def describe(self) -> str:
        """ "simulation" when every unit is simulated, else each unit's backend on one line (for
        the status line; test :attr:`simulated` instead of this text)."""
        if self.simulated:
            return "simulation"
        return ", ".join(f"{u}: {b}" for u, b in self.backends.items())

    def close(self) -> None:
        """Torque off and release every real arm (simulated ones need nothing)."""
        for arm in self.arms.values():
            if not arm.simulated:
                arm.close()

    def object_poses(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions [m] (k, 3) and quaternions (k, 4) of the scene's free bodies."""
        data, ids = self.follower.data, list(self.objects.values())
        return data.xpos[ids].copy(), data.xquat[ids].copy()


def build_sim_rig(
    config: RobotConfig,
    *,
    scene: SceneBuilder | None = None,
    seed: int | None = None,
    noise_std: float | None = None,
    period: float | None = None,
    units: tuple[str, ...] = ("leader", "follower", "editor"),
    hardware: Mapping[str, HardwareArm] | None = None,
    cameras: CameraSetup | None = None,
) -> SimRig:
    """The ``units`` at the home pose, a virtual hand on the simulated leader and editor.

    The follower stands in the scene, the others are bare arms. seed: the encoders' noise seeds
    derive from it (one per arm); period: control period [s]. Headless runs build only the
    units they drive (motion copying: the follower alone). hardware: units on real arms
    (opened by the caller, among ``units``); the others are simulated.
    """
    hardware = dict(hardware or {})
    if "follower" not in units or not set(units) <= {"leader", "follower", "editor"}:
        raise ConfigError(f"a rig needs the follower, among leader/follower/editor, not {units}")
    unused = sorted(set(hardware) - set(units))
    if unused:
        raise ConfigError(f"this run does not use the {' and '.join(unused)}; leave out its port")
    order = ("leader", "follower", "editor")
    # a real follower's scene is the real world; a simulated one stands in ``scene`` (None: a desk)
    spec = None if "follower" in hardware else (scene or desk_scene)(config)
    if spec is not None and cameras is not None and cameras.cameras:
        add_cameras(spec, cameras, config)
    arms: dict[str, RigArm] = {}
    for k, unit in enumerate(order):
        if unit in hardware:
            arms[unit] = hardware[unit]
        elif unit in units:
            arms[unit] = SimArm(
                config,
                spec if unit == "follower" else None,
                seed=None if seed is None else seed + k,
                noise_std=noise_std,
                period=period,
                # the follower steps at [simulation].timestep; the free arms may take longer steps
                timestep=None if unit == "follower" else free_arm_timestep(config, period),
            )
    home = home_pose(config)
    for arm in arms.values():
        if isinstance(arm, SimArm):
            arm.set_angles(home)
    hands = {u: VirtualHand(arms[u]) for u in ("leader", "editor") if isinstance(arms.get(u), SimArm)}
    objects = {}
    follower = arms["follower"]
    if isinstance(follower, SimArm):  # a real follower's objects are real: none to show
        model = follower.model
        for body in range(1, model.nbody):
            joint = model.body_jntadr[body]
            if model.body_jntnum[body] == 1 and model.jnt_type[joint] == mujoco.mjtJoint.mjJNT_FREE:
                objects[mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, body)] = body
    return SimRig(config, arms, hands, home, objects, release_gripper(config))
