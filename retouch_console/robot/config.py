"""The robot's configuration: ``robots/<name>/robot.toml``, read once into typed objects.

This file is the single source of every number about the robot (kinematics, inertials, limits,
servos, gains, safety, simulated-plant extras). The URDF and the MuJoCo model are generated from
it (:mod:`retouch_console.robot.description`). Errors name the file and the problem in one line.
"""

from __future__ import annotations

import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.cameras import NO_CAMERAS, CameraSetup, read_cameras
from retouch_console.robot.paths import robot_dir, user_profiles_dir
from retouch_console.robot.policy import DEFAULT_POLICY, PolicySetup, read_policy


@dataclass(frozen=True)
class ServoConfig:
    """One Dynamixel servo. torque_constant [N·m/A], current_limit [A]."""

    id: int
    model: str
    torque_constant: float
    current_limit: float
    servo_sign: int
    tick_min: int
    tick_max: int


@dataclass(frozen=True)
class MimicConfig:
    """A joint that follows another: q = multiplier · q_source + offset [rad]."""

    joint: str
    multiplier: float
    offset: float


@dataclass(frozen=True)
class SimJointConfig:
    """Simulated-plant extras: damping [N·m·s/rad], armature [kg·m²], frictionloss [N·m]."""

    damping: float
    armature: float
    frictionloss: float


@dataclass(frozen=True)
class JointConfig:
    """A revolute joint. origin [m] in the parent frame, axis in the child frame, limits [rad]."""

    name: str
    parent: str
    child: str
    origin: tuple[float, float, float]
    axis: tuple[float, float, float]
    lower: float
    upper: float
    effort: float
    velocity: float
    sim: SimJointConfig
    servo: ServoConfig | None = None
    mimic: MimicConfig | None = None


@dataclass(frozen=True)
class GeometryConfig:
    """A primitive shape: box ``size`` = full extents [m]; cylinder ``radius``, ``length`` [m]."""

    shape: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    rgba: tuple[float, float, float, float]
    color: str
    size: tuple[float, float, float] | None = None
    radius: float | None = None
    length: float | None = None


@dataclass(frozen=True)
class LinkConfig:
    """A link. mass [kg], com [m] and inertia [Ixx, Iyy, Izz, Ixy, Ixz, Iyz] about the COM."""

    name: str
    fixed_parent: str | None
    fixed_origin: tuple[float, float, float]
    mass: float
    com: tuple[float, float, float]
    inertia: tuple[float, float, float, float, float, float]
    geometry: tuple[GeometryConfig, ...]


@dataclass(frozen=True)
class ControlConfig:
    """Controller parameters. period [s], kp [1/s²], kd [1/s], kf [-], cutoff [rad/s] of the
    observers; velocity_cutoff [rad/s] of the pseudo-differentiator (``cutoff`` when absent)."""

    period: float
    kp: float
    kd: float
    kf: float
    alpha: float
    cutoff: np.ndarray
    inertia_floor: float
    profile: str
    gravity: float
    velocity_cutoff: np.ndarray


@dataclass(frozen=True)
class SafetyConfig:
    """Safety monitor limits (angles in rad, velocities in rad/s, times in s)."""

    joint_limit_margin: float
    velocity_limit: float
    start_pose_margin: float
    missed_deadlines_trip: int
    damping_gain: float
    damping_seconds: float
    ease_in_seconds: float
    release_seconds: float
    #: share of the velocity limit a scripted hand (headless ``record``) may plan for a joint
    scripted_velocity_fraction: float = 0.8


@dataclass(frozen=True)
class SimulationConfig:
    """MuJoCo plant: timestep [s], encoder ticks per revolution, angle noise std [rad], and the
    longest physics step of a free arm (leader, editor) [s] (``timestep`` when absent)."""

    timestep: float
    encoder_ticks: int
    noise_std: float
    free_arm_timestep: float


@dataclass(frozen=True)
class RuntimeConfig:
    """Where simulated units start and where Home eases them: home [rad] (n_joints,), inside
    the joint limits; release_gripper [rad]: the gripper angle Home first opens to."""

    home: np.ndarray
    release_gripper: float


@dataclass(frozen=True)
class HandGains:
    """The operator's virtual hand ([virtual_hand]): stiffness [N/m], damping [N·s/m],
    rotation_stiffness [N·m/rad], rotation_damping [N·m·s/rad], max_force [N], max_torque [N·m],
    gripper_stiffness [N·m/rad], gripper_damping [N·m·s/rad], gripper_open / gripper_closed:
    gripper angles [rad] for commands 0 and 1."""

    stiffness: float
    damping: float
    rotation_stiffness: float
    rotation_damping: float
    max_force: float
    max_torque: float
    gripper_stiffness: float
    gripper_damping: float
    gripper_open: float
    gripper_closed: float
    max_push: float
    max_push_seconds: float


@dataclass(frozen=True)
class ServoModel:
    """A Dynamixel model's facts ([dynamixel.models]): the model number a servo reports, and its
    largest Current Limit [current units]."""

    model_number: int
    current_limit_max: int


@dataclass(frozen=True)
class BusEmulatorConfig:
    """What a fresh emulated servo reports ([dynamixel.emulator]): firmware_version,
    input_voltage [V], temperature [°C], hold_stiffness [N·m/rad] and hold_damping [N·m·s/rad] of
    its position-mode hold, table_size and eeprom_end [bytes], read_only [start, end) address
    ranges, shutdown (the Shutdown register's default)."""

    firmware_version: int
    input_voltage: float
    temperature: int
    hold_stiffness: float
    hold_damping: float
    table_size: int
    eeprom_end: int
    read_only: tuple[tuple[int, int], ...]
    shutdown: int


@dataclass(frozen=True)
class DynamixelConfig:
    """The servo bus ([dynamixel]; read by the hardware backend and the bus emulator).

    baudrate [bit/s]; latency_timer_ms [ms]: the USB adapter's latency timer the loop needs;
    return_delay_time [2 µs units] and status_return_level: the register values required;
    fast_sync_read_firmware: the first firmware with Fast Sync Read; zero_tick: Present Position
    at 0 rad; velocity_unit [rad/s per unit] (the file's velocity_unit_rpm [rev/min]),
    current_unit [A per unit], voltage_unit [V per unit]; bus_watchdog_ms [ms];
    status_poll_ticks: ticks between Hardware Error Status reads; retries: of a failed read in a
    tick; failed_ticks_trip: consecutive failed ticks that stop the arm; reply_timeout_ms [ms]:
    margin of the SDK's reply timeout. models: model name -> :class:`ServoModel`;
    operating_mode: mode name -> register value (has "current" and "position"); address:
    register name -> (address, size) [bytes]; indirect_count: Indirect Address/Data pairs.
    """

    protocol: float
    baudrate: int
    latency_timer_ms: int
    return_delay_time: int
    status_return_level: int
    fast_sync_read_firmware: int
    zero_tick: int
    ticks_per_revolution: int
    velocity_unit: float
    current_unit: float
    voltage_unit: float
    bus_watchdog_ms: float
    status_poll_ticks: int
    retries: int
    failed_ticks_trip: int
    reply_timeout_ms: float
    models: dict[str, ServoModel]
    operating_mode: dict[str, int]
    address: dict[str, tuple[int, int]]
    indirect_count: int
    emulator: BusEmulatorConfig


#: The registers the driver and the emulator use: [dynamixel.address] must name each.
BUS_REGISTERS = (
    "model_number firmware_version return_delay_time operating_mode current_limit torque_enable "
    "status_return_level hardware_error_status bus_watchdog goal_current goal_position "
    "present_current present_velocity present_position present_input_voltage present_temperature "
    "indirect_address indirect_data"
).split()


@dataclass(frozen=True)
class RobotConfig:
    """Everything ``robot.toml`` says, with the 8 controlled joints in the software's order."""

    name: str
    description: str
    directory: Path
    base_link: str
    hand_link: str
    joints: tuple[JointConfig, ...]
    all_joints: tuple[JointConfig, ...]
    links: tuple[LinkConfig, ...]
    colors: dict[str, tuple[float, float, float, float]]
    control: ControlConfig
    safety: SafetyConfig
    simulation: SimulationConfig
    runtime: RuntimeConfig
    virtual_hand: HandGains
    #: the servo bus (None when the file has no [dynamixel] table: no hardware backend)
    dynamixel: DynamixelConfig | None = None
    #: [cameras]: the simulation's cameras, their rate [Hz] and image size [px].
    cameras: CameraSetup = NO_CAMERAS
    #: [policy]: how a learned leader reads and predicts the robot (its rate [Hz], noise).
    policy: PolicySetup = DEFAULT_POLICY
    #: The file's tables as read (every section is typed above: no room reads them raw).
    raw: dict[str, Any] = field(repr=False, default_factory=dict)

    @property
    def n_joints(self) -> int:
        """Number of controlled joints (8 on the CRANE-X7: 7 arm + gripper finger A)."""
        return len(self.joints)

    @property
    def gripper_index(self) -> int:
        """Index of the gripper's joint among the controlled joints: the one a mimic joint follows
        (finger B follows finger A), else the last."""
        return _gripper_index(self.joints, self.all_joints)

    @property
    def joint_names(self) -> list[str]:
        return [j.name for j in self.joints]

    @property
    def lower(self) -> np.ndarray:
        """Lower position limits [rad], shape (n_joints,)."""
        return np.array([j.lower for j in self.joints])

    @property
    def upper(self) -> np.ndarray:
        """Upper position limits [rad], shape (n_joints,)."""
        return np.array([j.upper for j in self.joints])

    @property
    def velocity_limit(self) -> np.ndarray:
        """Velocity limits [rad/s], shape (n_joints,)."""
        return np.array([j.velocity for j in self.joints])

    @property
    def torque_limit(self) -> np.ndarray:
        """Torque the controller may ask for [N·m]: the joint's effort, capped by its servo."""
        limits = []
        for j in self.joints:
            cap = j.effort
            if j.servo is not None:
                cap = min(cap, j.servo.torque_constant * j.servo.current_limit)
            limits.append(cap)
        return np.array(limits)

    @property
    def urdf_path(self) -> Path:
        return self.directory / f"{self.name}.urdf"

    def profile_path(self, name: str | None = None) -> Path:
        """The file of plant profile ``name`` (None: [control].profile).

        A path (with a separator, or ending in .toml) is that file; a name is the user's
        identified profile of that name if there is one, else the one shipped with the robot.
        """
        chosen = name or self.control.profile
        if os.sep in chosen or chosen.endswith(".toml"):
            return Path(chosen).expanduser()
        user = user_profiles_dir(self.name) / f"{chosen}.toml"
        return user if user.is_file() else self.shipped_profile_path(chosen)

    def shipped_profile_path(self, name: str) -> Path:
        """The profile ``name`` as shipped in the robot's folder (read only for the program)."""
        return self.directory / "profiles" / f"{name}.toml"

    def load_profile(self, name: str | None = None) -> dict[str, Any]:
        """The raw tables of a plant profile (nominal-model parameters) as a dict."""
        return read_toml(self.profile_path(name))


def _gripper_index(joints: tuple[JointConfig, ...], all_joints: tuple[JointConfig, ...]) -> int:
    names = [j.name for j in joints]
    for joint in all_joints:
        if joint.mimic is not None and joint.mimic.joint in names:
            return names.index(joint.mimic.joint)
    return len(names) - 1


#: The [virtual_hand] keys, in :class:`HandGains`' order (angles in degrees in the file).
HAND_KEYS = (
    "stiffness",
    "damping",
    "rotation_stiffness",
    "rotation_damping",
    "max_force",
    "max_torque",
    "gripper_stiffness",
    "gripper_damping",
    "gripper_open_deg",
    "gripper_closed_deg",
    "max_push",
    "max_push_seconds",
)


def read_toml(path: Path) -> dict[str, Any]:
    """Read a TOML file or raise a one-line :class:`ConfigError` naming it."""
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML ({exc})") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read ({exc.strerror})") from None


class _Reader:
    """Typed look-ups in one TOML table, with errors that name the file and the key."""

    def __init__(self, path: Path, table: Any, where: str) -> None:
        self.path, self.where = path, where
        if not isinstance(table, dict):
            self.fail(f"[{where}] must be a table")
        self.table: dict[str, Any] = table

    def fail(self, problem: str) -> None:
        raise ConfigError(f"{self.path}: {problem}")

    def get(self, key: str, kind: type | tuple[type, ...], default: Any = ...) -> Any:
        if key not in self.table:
            if default is ...:
                self.fail(f"[{self.where}] lacks '{key}'")
            return default
        value = self.table[key]
        kinds = kind if isinstance(kind, tuple) else (kind,)
        if float in kinds and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kinds) or isinstance(value, bool) and bool not in kinds:
            self.fail(f"[{self.where}] '{key}' must be {'/'.join(k.__name__ for k in kinds)}")
        if isinstance(value, float) and not math.isfinite(value):
            self.fail(f"[{self.where}] '{key}' must be finite")
        return value

    def vector(self, key: str, length: int, default: Any = ...) -> tuple[float, ...]:
        value = self.get(key, list, default)
        if value is default and default is not ...:
            return default
        if len(value) != length or not all(
            isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in value
        ):
            self.fail(f"[{self.where}] '{key}' must be {length} finite numbers")
        return tuple(float(v) for v in value)

    def sub(self, key: str, default: Any = ...) -> _Reader | None:
        if key not in self.table and default is not ...:
            return default
        where = key if self.where == "root" else f"{self.where}.{key}"  # as the file spells it
        return _Reader(self.path, self.get(key, dict), where)


def load_robot(name: str = "crane_x7", directory: Path | None = None) -> RobotConfig:
    """Load ``robot.toml`` of the named robot (or of ``directory``) and check it."""
    directory = Path(directory) if directory is not None else robot_dir(name)
    path = directory / "robot.toml"
    root = _Reader(path, read_toml(path), "root")
    robot = root.sub("robot")
    colors_table = root.sub("colors")
    colors = {key: colors_table.vector(key, 4) for key in colors_table.table}

    all_joints = tuple(_joint(path, i, t) for i, t in enumerate(root.get("joint", list)))
    links = tuple(_link(path, i, t, colors) for i, t in enumerate(root.get("link", list)))
    by_name = {j.name: j for j in all_joints}
    link_names = {link.name for link in links}
    for j in all_joints:
        for end in (j.parent, j.child):
            if end not in link_names:
                raise ConfigError(f"{path}: joint '{j.name}' names unknown link '{end}'")
        if j.mimic is not None and j.mimic.joint not in by_name:
            raise ConfigError(f"{path}: joint '{j.name}' mimics unknown joint '{j.mimic.joint}'")

    controlled = robot.get("controlled_joints", list)
    for joint_name in controlled:
        if joint_name not in by_name:
            raise ConfigError(f"{path}: controlled joint '{joint_name}' has no [[joint]] entry")
        if by_name[joint_name].servo is None:
            raise ConfigError(f"{path}: controlled joint '{joint_name}' has no servo")
    joints = tuple(by_name[n] for n in controlled)
    n = len(joints)

    c = root.sub("control")
    control = ControlConfig(
        period=c.get("period", float),
        kp=c.get("kp", float),
        kd=c.get("kd", float),
        kf=c.get("kf", float),
        alpha=c.get("alpha", float),
        cutoff=np.array(c.vector("cutoff", n)),
        inertia_floor=c.get("inertia_floor", float),
        profile=c.get("profile", str),
        gravity=c.get("gravity", float),
        velocity_cutoff=np.array(c.vector("velocity_cutoff", n, c.vector("cutoff", n))),
    )
    if control.period <= 0 or not 0.0 <= control.alpha <= 1.0:
        raise ConfigError(f"{path}: [control] needs period > 0 and 0 <= alpha <= 1")
    s = root.sub("safety")
    safety = SafetyConfig(
        joint_limit_margin=math.radians(s.get("joint_limit_margin_deg", float)),
        velocity_limit=s.get("velocity_limit", float),
        start_pose_margin=math.radians(s.get("start_pose_margin_deg", float)),
        missed_deadlines_trip=s.get("missed_deadlines_trip", int),
        damping_gain=s.get("damping_gain", float),
        damping_seconds=s.get("damping_seconds", float),
        ease_in_seconds=s.get("ease_in_seconds", float),
        release_seconds=s.get("release_seconds", float),
        scripted_velocity_fraction=s.get("scripted_velocity_fraction", float, 0.8),
    )
    m = root.sub("simulation")
    simulation = SimulationConfig(
        timestep=m.get("timestep", float),
        encoder_ticks=m.get("encoder_ticks", int),
        noise_std=m.get("noise_std", float),
        free_arm_timestep=m.get("free_arm_timestep", float, m.get("timestep", float)),
    )
    if simulation.timestep <= 0 or simulation.free_arm_timestep <= 0:
        m.fail("[simulation] 'timestep' and 'free_arm_timestep' must be positive")
    lower = np.array([j.lower for j in joints])
    upper = np.array([j.upper for j in joints])
    r = root.sub("runtime")
    if not isinstance(r.table.get("home_deg"), list) or len(r.table["home_deg"]) != n:
        r.fail(f"[runtime] home_deg must list {n} angles")
    home = np.radians(np.array(r.vector("home_deg", n)))
    if np.any(home < lower) or np.any(home > upper):
        r.fail("[runtime] home_deg is outside the joint limits")
    if isinstance(r.table.get("release_gripper_deg"), bool) or not isinstance(
        r.table.get("release_gripper_deg"), (int, float)
    ):
        r.fail("[runtime] release_gripper_deg must be a number")
    release = math.radians(r.get("release_gripper_deg", float))
    gripper = _gripper_index(joints, all_joints)
    if not lower[gripper] <= release <= upper[gripper]:
        r.fail("[runtime] release_gripper_deg is outside the gripper's limits")
    h = root.sub("virtual_hand")
    hand = {key: h.get(key, float) for key in HAND_KEYS}
    hand["gripper_open"] = math.radians(hand.pop("gripper_open_deg"))
    hand["gripper_closed"] = math.radians(hand.pop("gripper_closed_deg"))
    dynamixel = root.sub("dynamixel", None)
    bus = None if dynamixel is None else _dynamixel(dynamixel, joints)
    return RobotConfig(
        name=robot.get("name", str),
        description=robot.get("description", str, ""),
        directory=directory,
        base_link=robot.get("base_link", str),
        hand_link=robot.get("hand_link", str),
        joints=joints,
        all_joints=all_joints,
        links=links,
        colors=colors,
        control=control,
        safety=safety,
        simulation=simulation,
        runtime=RuntimeConfig(home=home, release_gripper=release),
        virtual_hand=HandGains(**hand),
        dynamixel=bus,
        cameras=read_cameras(root.sub("cameras", None)),
        policy=read_policy(root.sub("policy", None)),
        raw=root.table,
    )


def _pair(r: _Reader, key: str, value: Any, what: str) -> tuple[int, int]:
    """``value`` as two integers, else a one-line error naming ``key`` and ``what`` they are."""
    if not (
        isinstance(value, list)
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) for v in value)
    ):
        r.fail(f"[{r.where}] '{key}' must be {what}")
    return value[0], value[1]


def _dynamixel(d: _Reader, joints: tuple[JointConfig, ...]) -> DynamixelConfig:
    """[dynamixel], checked against the controlled joints' servos."""
    models = {}
    m = d.sub("models")
    for model in m.table:
        facts = m.sub(model)
        models[model] = ServoModel(facts.get("model_number", int), facts.get("current_limit_max", int))
    a = d.sub("address")
    registers = {key: value for key, value in a.table.items() if key != "indirect_count"}
    address = {key: _pair(a, key, value, "[address, size]") for key, value in registers.items()}
    for key in BUS_REGISTERS:
        if key not in address:
            a.fail(f"[{a.where}] lacks '{key}'")
    o = d.sub("operating_mode")
    modes = {key: o.get(key, int) for key in o.table}
    for key in ("current", "position"):
        if key not in modes:
            o.fail(f"[{o.where}] lacks '{key}'")
    e = d.sub("emulator")
    emulator = BusEmulatorConfig(
        firmware_version=e.get("firmware_version", int),
        input_voltage=e.get("input_voltage", float),
        temperature=e.get("temperature", int),
        hold_stiffness=e.get("hold_stiffness", float),
        hold_damping=e.get("hold_damping", float),
        table_size=e.get("table_size", int),
        eeprom_end=e.get("eeprom_end", int),
        read_only=tuple(_pair(e, "read_only", v, "[start, end] pairs") for v in e.get("read_only", list)),
        shutdown=e.get("shutdown", int),
    )
    bus = DynamixelConfig(
        protocol=d.get("protocol", float),
        baudrate=d.get("baudrate", int),
        latency_timer_ms=d.get("latency_timer_ms", int),
        return_delay_time=d.get("return_delay_time", int),
        status_return_level=d.get("status_return_level", int),
        fast_sync_read_firmware=d.get("fast_sync_read_firmware", int),
        zero_tick=d.get("zero_tick", int),
        ticks_per_revolution=d.get("ticks_per_revolution", int),
        velocity_unit=d.get("velocity_unit_rpm", float) * 2.0 * math.pi / 60.0,
        current_unit=d.get("current_unit", float),
        voltage_unit=d.get("voltage_unit", float),
        bus_watchdog_ms=d.get("bus_watchdog_ms", float),
        status_poll_ticks=d.get("status_poll_ticks", int),
        retries=d.get("retries", int),
        failed_ticks_trip=d.get("failed_ticks_trip", int),
        reply_timeout_ms=d.get("reply_timeout_ms", float),
        models=models,
        operating_mode=modes,
        address=address,
        indirect_count=a.get("indirect_count", int),
        emulator=emulator,
    )
    for joint in joints:
        s = joint.servo
        if s.model not in models:
            d.fail(f"joint '{joint.name}' servo model '{s.model}' not in [dynamixel.models]")
        if s.servo_sign not in (1, -1):
            d.fail(f"joint '{joint.name}' servo_sign must be 1 or -1")
        # robot.toml states limits rounded to 10 mA; only a clearly larger value is an error.
        largest = models[s.model].current_limit_max
        if s.current_limit / bus.current_unit > 1.01 * largest:
            d.fail(
                f"joint '{joint.name}' current_limit {s.current_limit} A exceeds the "
                f"{s.model}'s {largest * bus.current_unit:.2f} A"
            )
    ids = [j.servo.id for j in joints]
    if len(set(ids)) != len(ids):
        d.fail(f"servo IDs must be distinct, got {ids}")
    return bus


def _joint(path: Path, index: int, table: Any) -> JointConfig:
    r = _Reader(path, table, f"joint #{index + 1}")
    name = r.get("name", str)
    r.where = f"joint '{name}'"
    lower, upper = math.radians(r.get("lower_deg", float)), math.radians(r.get("upper_deg", float))
    if lower >= upper:
        r.fail(f"[{r.where}] lower_deg must be below upper_deg")
    sim = r.sub("sim")
    servo = r.sub("servo", None)
    mimic = r.sub("mimic", None)
    return JointConfig(
        name=name,
        parent=r.get("parent", str),
        child=r.get("child", str),
        origin=r.vector("origin", 3),
        axis=r.vector("axis", 3),
        lower=lower,
        upper=upper,
        effort=r.get("effort", float),
        velocity=r.get("velocity", float),
        sim=SimJointConfig(
            damping=sim.get("damping", float),
            armature=sim.get("armature", float),
            frictionloss=sim.get("frictionloss", float),
        ),
        servo=None
        if servo is None
        else ServoConfig(
            id=servo.get("id", int),
            model=servo.get("model", str),
            torque_constant=servo.get("torque_constant", float),
            current_limit=servo.get("current_limit", float),
            servo_sign=servo.get("servo_sign", int),
            tick_min=servo.get("tick_min", int),
            tick_max=servo.get("tick_max", int),
        ),
        mimic=None
        if mimic is None
        else MimicConfig(
            joint=mimic.get("joint", str),
            multiplier=mimic.get("multiplier", float),
            offset=mimic.get("offset", float),
        ),
    )


def _link(path: Path, index: int, table: Any, colors: dict) -> LinkConfig:
    r = _Reader(path, table, f"link #{index + 1}")
    name = r.get("name", str)
    r.where = f"link '{name}'"
    shapes = []
    for k, g in enumerate(r.get("geometry", list, [])):
        gr = _Reader(path, g, f"link '{name}' geometry #{k + 1}")
        shape = gr.get("shape", str)
        color = gr.get("color", str)
        if color not in colors:
            gr.fail(f"[{gr.where}] unknown color '{color}'")
        common = dict(
            shape=shape,
            xyz=gr.vector("xyz", 3),
            rpy=gr.vector("rpy", 3, (0.0, 0.0, 0.0)),
            rgba=colors[color],
            color=color,
        )
        if shape == "box":
            shapes.append(GeometryConfig(size=gr.vector("size", 3), **common))
        elif shape == "cylinder":
            shapes.append(
                GeometryConfig(radius=gr.get("radius", float), length=gr.get("length", float), **common)
            )
        else:
            gr.fail(f"[{gr.where}] shape must be 'box' or 'cylinder', not '{shape}'")
    mass = r.get("mass", float, 0.0)
    if mass < 0:
        r.fail(f"[{r.where}] mass must not be negative")
    return LinkConfig(
        name=name,
        fixed_parent=r.get("fixed_parent", str, None),
        fixed_origin=r.vector("fixed_origin", 3, (0.0, 0.0, 0.0)),
        mass=mass,
        com=r.vector("com", 3, (0.0, 0.0, 0.0)),
        inertia=r.vector("inertia", 6, (0.0,) * 6),
        geometry=tuple(shapes),
    )
