"""Servo units <-> SI, per joint: position ticks <-> rad, velocity units <-> rad/s, current
units <-> A <-> N·m. Pure functions over arrays in the robot's joint order.

The servo's positive direction maps onto the joint axis through ``sign`` (+1 or -1); torque is
current × torque constant (a per-joint calibration value from robot.toml).
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.dynamixel.settings import BusSettings


def ticks_to_angle(ticks: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Present Position [ticks] -> joint angle [rad]: sign · (ticks − zero) · 2π / ticks_per_rev."""
    return bus.signs * (np.asarray(ticks, dtype=float) - bus.zero_tick) * bus.tick_position_unit


def angle_to_ticks(angle: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Joint angle [rad] -> Goal/Present Position [ticks], rounded to the nearest tick (int64)."""
    ticks = np.round(bus.signs * np.asarray(angle, dtype=float) / bus.tick_position_unit) + bus.zero_tick
    return ticks.astype(np.int64)


def units_to_velocity(units: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Present Velocity [units of velocity_unit_rpm] -> joint velocity [rad/s]."""
    return bus.signs * np.asarray(units, dtype=float) * bus.velocity_unit


def velocity_to_units(velocity: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Joint velocity [rad/s] -> Present Velocity [units], rounded (int64)."""
    return np.round(bus.signs * np.asarray(velocity, dtype=float) / bus.velocity_unit).astype(np.int64)


def units_to_current(units: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Present/Goal Current [units] -> motor current [A] in the joint's direction."""
    return bus.signs * np.asarray(units, dtype=float) * bus.current_unit


def current_to_torque(current: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Motor current [A] -> joint torque [N·m] (× the per-joint torque constant)."""
    return np.asarray(current, dtype=float) * bus.torque_constants


def torque_to_current(torque: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Joint torque [N·m] -> motor current [A] (÷ the per-joint torque constant)."""
    return np.asarray(torque, dtype=float) / bus.torque_constants


def torque_to_goal_units(torque: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Joint torque [N·m] -> Goal Current [units] (int64), clamped to each joint's current limit.

    Non-finite torques are the caller's fault and must not reach here; they raise ValueError.
    """
    torque = np.asarray(torque, dtype=float)
    if not np.all(np.isfinite(torque)):
        raise ValueError("non-finite torque")
    limit_units = current_limit_units(bus)
    units = np.round(bus.signs * torque_to_current(torque, bus) / bus.current_unit)
    return np.clip(units, -limit_units, limit_units).astype(np.int64)


def current_limit_units(bus: BusSettings) -> np.ndarray:
    """Each joint's current limit [A] in Goal Current units, at most its model's register maximum."""
    model_max = np.array([s.current_limit_max for s in bus.servos], dtype=float)
    return np.minimum(np.round(bus.current_limits / bus.current_unit), model_max)


def units_to_torque(units: np.ndarray, bus: BusSettings) -> np.ndarray:
    """Present/Goal Current [units] -> joint torque [N·m]."""
    return current_to_torque(units_to_current(units, bus), bus)
