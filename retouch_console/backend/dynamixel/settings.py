"""The bus's facts, from ``robot.toml``: per-joint servos and the ``[dynamixel]`` section.

Nothing about a servo is a constant in code: IDs, models, torque constants, current limits,
signs and tick limits come from each ``[[joint]].servo``; model numbers, units, addresses and
the bus's timing rules from ``[dynamixel]``. The robot's loader reads and checks both (a missing
or malformed key is a one-line :class:`ConfigError` naming the file and the key); this module
shapes them for the driver and the emulator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.config import DynamixelConfig, RobotConfig


@dataclass(frozen=True)
class Register:
    """One control-table entry: byte address and size [bytes]."""

    address: int
    size: int


@dataclass(frozen=True)
class ServoSpec:
    """One joint's servo. torque_constant [N·m/A], current_limit [A], ticks in servo units."""

    joint: str
    id: int
    model: str
    model_number: int
    torque_constant: float
    current_limit: float
    sign: int
    tick_min: int
    tick_max: int
    current_limit_max: int


@dataclass(frozen=True)
class BusSettings(DynamixelConfig):
    """Everything the driver and the emulator need about one arm's bus: the robot's
    ``[dynamixel]`` table (:class:`DynamixelConfig`, its fields and units), and

    servos: the joints' servos in the robot's joint order; registers: register name ->
    :class:`Register` (the table's ``address`` pairs, made once); period [s]: the control
    period; joint_limit_margin [rad]: how far past a joint's tick limits a reading may lie.
    """

    servos: tuple[ServoSpec, ...]
    registers: dict[str, Register]
    period: float
    joint_limit_margin: float

    @property
    def ids(self) -> list[int]:
        """Servo IDs in the robot's joint order."""
        return [s.id for s in self.servos]

    @property
    def n(self) -> int:
        return len(self.servos)

    @property
    def signs(self) -> np.ndarray:
        return np.array([s.sign for s in self.servos], dtype=float)

    @property
    def torque_constants(self) -> np.ndarray:
        """Per-joint torque constants [N·m/A]."""
        return np.array([s.torque_constant for s in self.servos])

    @property
    def current_limits(self) -> np.ndarray:
        """Per-joint current limits [A]."""
        return np.array([s.current_limit for s in self.servos])

    @property
    def tick_position_unit(self) -> float:
        """Radians per position tick."""
        return 2.0 * math.pi / self.ticks_per_revolution

    def servo(self, servo_id: int) -> ServoSpec:
        for s in self.servos:
            if s.id == servo_id:
                return s
        raise ConfigError(f"no servo with ID {servo_id} in the configuration")

    def name(self, servo_id: int) -> str:
        """'servo ID 5 (elbow)' for messages."""
        try:
            return f"servo ID {servo_id} ({self.servo(servo_id).joint})"
        except ConfigError:
            return f"servo ID {servo_id}"

    def reg(self, name: str) -> Register:
        return self.registers[name]

    @property
    def bus_watchdog_units(self) -> int:
        """Bus Watchdog register value (units of 20 ms) for bus_watchdog_ms."""
        return max(1, int(round(self.bus_watchdog_ms / 20.0)))


def bus_settings(config: RobotConfig) -> BusSettings:
    """The bus settings of ``config``: its joints' servos and its ``[dynamixel]`` table (both read
    and checked by the robot's loader)."""
    bus = config.dynamixel
    if bus is None:
        path = config.directory / "robot.toml"
        raise ConfigError(f"{path}: lacks the [dynamixel] table (needed by the hardware backend)")
    servos = tuple(
        ServoSpec(
            joint=joint.name,
            id=joint.servo.id,
            model=joint.servo.model,
            model_number=bus.models[joint.servo.model].model_number,
            torque_constant=joint.servo.torque_constant,
            current_limit=joint.servo.current_limit,
            sign=joint.servo.servo_sign,
            tick_min=joint.servo.tick_min,
            tick_max=joint.servo.tick_max,
            current_limit_max=bus.models[joint.servo.model].current_limit_max,
        )
        for joint in config.joints
    )
    table = {f.name: getattr(bus, f.name) for f in fields(DynamixelConfig)}
    return BusSettings(
        **table,
        servos=servos,
        registers={name: Register(*pair) for name, pair in bus.address.items()},
        period=config.control.period,
        joint_limit_margin=config.safety.joint_limit_margin,
    )
