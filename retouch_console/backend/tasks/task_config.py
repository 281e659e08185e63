"""The test-tube transfer's numbers (``tube_transfer.toml``), read once into typed objects."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.config import read_toml

TASK_FILE = Path(__file__).with_name("tube_transfer.toml")


@dataclass(frozen=True)
class RackConfig:
    """One rack: middle hole's centre (x, y) [m] on the desk, yaw [rad] of its row of holes."""

    name: str
    center_xy: tuple[float, float]
    yaw: float

    def hole_centers(self, holes: int, pitch: float) -> np.ndarray:
        """Hole centres (holes, 2) [m] in the world, index 0 first along the row."""
        offsets = (np.arange(holes) - (holes - 1) / 2.0) * pitch
        direction = np.array([math.cos(self.yaw), math.sin(self.yaw)])
        return np.asarray(self.center_xy) + offsets[:, None] * direction


@dataclass(frozen=True)
class TubeTask:
    """Everything about the scene, the contacts, the success thresholds and the trials."""

    base_pos: tuple[float, float, float]
    base_yaw: float
    desk_size: tuple[float, float, float]
    desk_center_xy: tuple[float, float]
    desk_friction: tuple[float, float, float]
    floor_depth: float
    tube_radius: float
    tube_length: float
    tube_mass: float
    tube_friction: tuple[float, float, float]
    start_rack: str
    start_hole: int
    rack_height: float
    hole_diameter: float
    hole_sides: int
    holes: int
    pitch: float
    plate_thickness: float
    base_plate_thickness: float
    base_hole_diameter: float
    top_chamfer: float
    base_chamfer: float
    rack_margin: float
    leg_thickness: float
    rack_friction: tuple[float, float, float]
    racks: dict[str, RackConfig]
    target_rack: str
    target_hole: int
    contact: dict
    max_tilt: float
    seat_height: float
    lying_tilt: float
    lift_height: float
    settle_seconds: float
    noise_std: float
    tube_offset: float
    friction_scale: float
    #: the rate [Hz] of the follower's traces a trial sends back (``[results] trace_rate``)
    trace_rate: float

    @property
    def clearance(self) -> float:
        """Radial clearance [m] between the tube and a hole's walls."""
        return self.hole_diameter / 2.0 - self.tube_radius

    def hole_centers(self, rack: str) -> np.ndarray:
        """The named rack's hole centres (holes, 2) [m]."""
        return self.racks[rack].hole_centers(self.holes, self.pitch)

    def start_xy(self) -> np.ndarray:
        """Centre (x, y) [m] of the hole the tube starts in."""
        return self.hole_centers(self.start_rack)[self.start_hole]

    def target_xy(self) -> np.ndarray:
        """Centre (x, y) [m] of the target hole."""
        return self.hole_centers(self.target_rack)[self.target_hole]


def load_task(path: Path | None = None) -> TubeTask:
    """Read the task file (default: the packaged ``tube_transfer.toml``) and check it."""
    path = Path(path) if path is not None else TASK_FILE
    raw = read_toml(path)

    def section(name: str) -> dict:
        if not isinstance(raw.get(name), dict):
            raise ConfigError(f"{path}: lacks the [{name}] table")
        return raw[name]

    def number(table: dict, where: str, key: str) -> float:
        value = table.get(key)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            raise ConfigError(f"{path}: [{where}] '{key}' must be a finite number")
        return float(value)

    def vector(table: dict, where: str, key: str, n: int) -> tuple[float, ...]:
        value = table.get(key)
        if not isinstance(value, list) or len(value) != n:
            raise ConfigError(f"{path}: [{where}] '{key}' must be {n} numbers")
        return tuple(number({key: v}, where, key) for v in value)

    arm, desk, tube, rack = section("arm"), section("desk"), section("tube"), section("rack")
    contact, success, rnd = section("contact"), section("success"), section("randomization")
    racks_raw = section("racks")
    racks = {}
    target = None
    for name, table in racks_raw.items():
        where = f"racks.{name}"
        racks[name] = RackConfig(
            name=name,
            center_xy=vector(table, where, "center_xy", 2),
            yaw=math.radians(number(table, where, "yaw_deg")),
        )
        if "target_hole" in table:
            target = (name, int(number(table, where, "target_hole")))
    if target is None:
        raise ConfigError(f"{path}: no rack names a 'target_hole'")
    holes = int(number(rack, "rack", "holes"))
    start_rack = str(tube.get("start_rack"))
    if start_rack not in racks:
        raise ConfigError(f"{path}: [tube] start_rack '{start_rack}' is not a rack")
    start_hole = int(number(tube, "tube", "start_hole"))
    for index in (start_hole, target[1]):
        if not 0 <= index < holes:
            raise ConfigError(f"{path}: hole index {index} outside 0..{holes - 1}")
    task = TubeTask(
        base_pos=vector(arm, "arm", "base_pos", 3),
        base_yaw=math.radians(number(arm, "arm", "base_yaw_deg")),
        desk_size=vector(desk, "desk", "size", 3),
        desk_center_xy=vector(desk, "desk", "center_xy", 2),
        desk_friction=vector(desk, "desk", "friction", 3),
        floor_depth=number(desk, "desk", "floor_depth"),
        tube_radius=number(tube, "tube", "radius"),
        tube_length=number(tube, "tube", "length"),
        tube_mass=number(tube, "tube", "mass"),
        tube_friction=vector(tube, "tube", "friction", 3),
        start_rack=start_rack,
        start_hole=start_hole,
        rack_height=number(rack, "rack", "height"),
        hole_diameter=number(rack, "rack", "hole_diameter"),
        hole_sides=int(number(rack, "rack", "hole_sides")),
        holes=holes,
        pitch=number(rack, "rack", "pitch"),
        plate_thickness=number(rack, "rack", "plate_thickness"),
        base_plate_thickness=number(rack, "rack", "base_plate_thickness"),
        base_hole_diameter=number(rack, "rack", "base_hole_diameter"),
        top_chamfer=number(rack, "rack", "top_chamfer"),
        base_chamfer=number(rack, "rack", "base_chamfer"),
        rack_margin=number(rack, "rack", "margin"),
        leg_thickness=number(rack, "rack", "leg_thickness"),
        rack_friction=vector(rack, "rack", "friction", 3),
        racks=racks,
        target_rack=target[0],
        target_hole=target[1],
        contact=dict(contact),
        max_tilt=math.radians(number(success, "success", "max_tilt_deg")),
        seat_height=number(success, "success", "seat_height"),
        lying_tilt=math.radians(number(success, "success", "lying_tilt_deg")),
        lift_height=number(success, "success", "lift_height"),
        settle_seconds=number(success, "success", "settle_seconds"),
        noise_std=number(rnd, "randomization", "noise_std"),
        tube_offset=number(rnd, "randomization", "tube_offset"),
        friction_scale=number(rnd, "randomization", "friction_scale"),
        trace_rate=number(section("results"), "results", "trace_rate"),
    )
    if not task.trace_rate > 0:
        raise ConfigError(f"{path}: [results] trace_rate must be > 0 Hz")
    if task.clearance <= 0 or task.tube_length <= 2 * task.tube_radius or task.tube_mass <= 0:
        raise ConfigError(f"{path}: the tube must be thinner than the hole, longer than wide, and have mass")
    widest = max(task.hole_diameter + 2 * task.top_chamfer, task.base_hole_diameter + 2 * task.base_chamfer)
    if task.hole_sides < 6 or task.pitch <= widest:
        raise ConfigError(f"{path}: [rack] needs hole_sides >= 6 and pitch > the chamfered holes")
    if not (
        0 <= task.top_chamfer < task.plate_thickness
        and (task.base_plate_thickness == 0 or 0 <= task.base_chamfer < task.base_plate_thickness)
    ):
        raise ConfigError(f"{path}: [rack] chamfers must be shallower than their plates")
    return task


@dataclass(frozen=True)
class TakeBounds:
    """How far a seeded take (``record --seed``) may differ from the nominal one (``[takes]``):
    noise_std [rad] (the encoders' noise on every simulated arm), waypoint_jitter [m] (± per axis),
    timing_jitter [-] (± share of each segment's duration), start_pause [s] (0 .. this),
    tube_offset [m] (± per axis, the tube and its rack)."""

    noise_std: float
    waypoint_jitter: float
    timing_jitter: float
    start_pause: float
    tube_offset: float


def load_take_bounds(path: Path | None = None) -> TakeBounds:
    """``[takes]`` of the task file (default: the packaged one), checked: every bound ≥ 0 and a
    timing jitter below 1 (a segment never shrinks to nothing)."""
    path = Path(path) if path is not None else TASK_FILE
    raw = read_toml(path)
    out = {}
    for where, key in (
        ("takes", "noise_std"),
        ("takes", "waypoint_jitter"),
        ("takes", "timing_jitter"),
        ("takes", "start_pause"),
        ("takes", "tube_offset"),
    ):
        table = raw.get(where)
        value = table.get(key) if isinstance(table, dict) else None
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not number or not math.isfinite(value) or value < 0:
            raise ConfigError(f"{path}: [{where}] '{key}' must be a finite number >= 0")
        out[key] = float(value)
    if out["timing_jitter"] >= 1.0:
        raise ConfigError(f"{path}: [takes] 'timing_jitter' must be below 1")
    return TakeBounds(**out)
