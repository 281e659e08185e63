"""The bus's facts, read from ``robot.toml``: per-joint servos and the ``[dynamixel]`` section.

Nothing about a servo is a constant in code: IDs, models, torque constants, current limits,
signs and tick limits come from each ``[[joint]].servo``; model numbers, units, addresses and
the bus's timing rules from ``[dynamixel]``. A missing or malformed key is a one-line
:class:`ConfigError` naming the file and the key.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from retouch_console.errors import ConfigError
from retouch_console.robot.config import RobotConfig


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
class EmulatorDefaults:
    """What a fresh emulated servo reports. input_voltage [V], temperature [°C], hold gains."""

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
class BusSettings:
    """Everything the driver and the emulator need about one arm's bus.

    baudrate [bit/s]; latency_timer_ms [ms]; velocity_unit [rad/s per unit]; current_unit [A per
    unit]; period [s] (the control period); reply_timeout_ms [ms] of margin on the SDK's timeout.
    """

    servos: tuple[ServoSpec, ...]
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
    indirect_count: int
    bus_watchdog_ms: float
    status_poll_ticks: int
    retries: int
    failed_ticks_trip: int
    reply_timeout_ms: float
    models: dict[str, dict[str, int]]
    operating_mode: dict[str, int]
    address: dict[str, Register]
    emulator: EmulatorDefaults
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
        return self.address[name]

    @property
    def bus_watchdog_units(self) -> int:
        """Bus Watchdog register value (units of 20 ms) for bus_watchdog_ms."""
        return max(1, int(round(self.bus_watchdog_ms / 20.0)))


def bus_settings(config: RobotConfig) -> BusSettings:
    """Read the bus settings of ``config`` (its joints' servos and its ``[dynamixel]`` table)."""
    path = config.directory / "robot.toml"
    raw = config.raw.get("dynamixel")
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: lacks the [dynamixel] table (needed by the hardware backend)")

    def get(table: dict[str, Any], key: str, kind: type, where: str = "dynamixel") -> Any:
        if key not in table:
            raise ConfigError(f"{path}: [{where}] lacks '{key}'")
        value = table[key]
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or isinstance(value, bool):
            raise ConfigError(f"{path}: [{where}] '{key}' must be {kind.__name__}")
        return value

    models_raw = get(raw, "models", dict)
    models: dict[str, dict[str, int]] = {}
    for model, facts in models_raw.items():
        where = f"dynamixel.models.{model}"
        if not isinstance(facts, dict):
            raise ConfigError(f"{path}: [{where}] must be a table")
        models[model] = {
            "model_number": get(facts, "model_number", int, where),
            "current_limit_max": get(facts, "current_limit_max", int, where),
        }
    address: dict[str, Register] = {}
    address_table = dict(get(raw, "address", dict))
    indirect_count = get(address_table, "indirect_count", int, "dynamixel.address")
    del address_table["indirect_count"]
    for key, value in address_table.items():
        if not (isinstance(value, list) and len(value) == 2 and all(isinstance(v, int) for v in value)):
            raise ConfigError(f"{path}: [dynamixel.address] '{key}' must be [address, size]")
        address[key] = Register(value[0], value[1])
    needed = (
        "model_number firmware_version return_delay_time operating_mode current_limit torque_enable "
        "status_return_level hardware_error_status bus_watchdog goal_current goal_position "
        "present_current present_velocity present_position present_input_voltage present_temperature "
        "indirect_address indirect_data"
    ).split()
    for key in needed:
        if key not in address:
            raise ConfigError(f"{path}: [dynamixel.address] lacks '{key}'")
    modes = {k: int(v) for k, v in get(raw, "operating_mode", dict).items()}
    for key in ("current", "position"):
        if key not in modes:
            raise ConfigError(f"{path}: [dynamixel.operating_mode] lacks '{key}'")

    current_unit = get(raw, "current_unit", float)
    servos = []
    for joint in config.joints:
        s = joint.servo
        if s.model not in models:
            raise ConfigError(
                f"{path}: joint '{joint.name}' servo model '{s.model}' not in [dynamixel.models]"
            )
        if s.servo_sign not in (1, -1):
            raise ConfigError(f"{path}: joint '{joint.name}' servo_sign must be 1 or -1")
        # robot.toml states limits rounded to 10 mA; only a clearly larger value is an error.
        if s.current_limit / current_unit > 1.01 * models[s.model]["current_limit_max"]:
            raise ConfigError(
                f"{path}: joint '{joint.name}' current_limit {s.current_limit} A exceeds the "
                f"{s.model}'s {models[s.model]['current_limit_max'] * current_unit:.2f} A"
            )
        servos.append(
            ServoSpec(
                joint=joint.name,
                id=s.id,
                model=s.model,
                model_number=models[s.model]["model_number"],
                torque_constant=s.torque_constant,
                current_limit=s.current_limit,
                sign=s.servo_sign,
                tick_min=s.tick_min,
                tick_max=s.tick_max,
                current_limit_max=models[s.model]["current_limit_max"],
            )
        )
    ids = [s.id for s in servos]
    if len(set(ids)) != len(ids):
        raise ConfigError(f"{path}: servo IDs must be distinct, got {ids}")

    emu = get(raw, "emulator", dict)
    where = "dynamixel.emulator"
    return BusSettings(
        servos=tuple(servos),
        protocol=get(raw, "protocol", float),
        baudrate=get(raw, "baudrate", int),
        latency_timer_ms=get(raw, "latency_timer_ms", int),
        return_delay_time=get(raw, "return_delay_time", int),
        status_return_level=get(raw, "status_return_level", int),
        fast_sync_read_firmware=get(raw, "fast_sync_read_firmware", int),
        zero_tick=get(raw, "zero_tick", int),
        ticks_per_revolution=get(raw, "ticks_per_revolution", int),
        velocity_unit=get(raw, "velocity_unit_rpm", float) * 2.0 * math.pi / 60.0,
        current_unit=current_unit,
        voltage_unit=get(raw, "voltage_unit", float),
        indirect_count=indirect_count,
        bus_watchdog_ms=get(raw, "bus_watchdog_ms", float),
        status_poll_ticks=get(raw, "status_poll_ticks", int),
        retries=get(raw, "retries", int),
        failed_ticks_trip=get(raw, "failed_ticks_trip", int),
        reply_timeout_ms=get(raw, "reply_timeout_ms", float),
        models=models,
        operating_mode=modes,
        address=address,
        emulator=EmulatorDefaults(
            firmware_version=get(emu, "firmware_version", int, where),
            input_voltage=get(emu, "input_voltage", float, where),
            temperature=get(emu, "temperature", int, where),
            hold_stiffness=get(emu, "hold_stiffness", float, where),
            hold_damping=get(emu, "hold_damping", float, where),
            table_size=get(emu, "table_size", int, where),
            eeprom_end=get(emu, "eeprom_end", int, where),
            read_only=tuple((int(a), int(b)) for a, b in get(emu, "read_only", list, where)),
            shutdown=get(emu, "shutdown", int, where),
        ),
        period=config.control.period,
        joint_limit_margin=config.safety.joint_limit_margin,
    )
