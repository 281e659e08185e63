"""Unit conversions, exact: ticks <-> rad, velocity units <-> rad/s, current units <-> A <-> N·m."""

import dataclasses
import math

import numpy as np
import pytest

from retouch_console.backend.dynamixel import conversions as cv


def test_position_ticks_to_radians_exactly(bus):
    n = bus.n
    assert np.array_equal(cv.ticks_to_angle(np.full(n, bus.zero_tick), bus), np.zeros(n))
    quarter = bus.zero_tick + bus.ticks_per_revolution // 4
    np.testing.assert_allclose(cv.ticks_to_angle(np.full(n, quarter), bus), math.pi / 2, rtol=0, atol=1e-15)
    ticks = np.arange(0, 4096, 37)[:n] + 100
    assert np.array_equal(cv.angle_to_ticks(cv.ticks_to_angle(ticks, bus), bus), ticks)


def test_sign_flips_the_direction(bus):
    flipped = dataclasses.replace(
        bus, servos=tuple(dataclasses.replace(s, sign=-1) if k == 1 else s for k, s in enumerate(bus.servos))
    )
    ticks = np.full(bus.n, bus.zero_tick + 100)
    angle = cv.ticks_to_angle(ticks, flipped)
    assert angle[1] == -angle[0] and angle[0] > 0
    assert np.array_equal(cv.angle_to_ticks(angle, flipped), ticks)
    assert cv.torque_to_goal_units(np.full(bus.n, 1.0), flipped)[1] < 0


def test_velocity_unit_is_0229_rpm(bus):
    rad_s = cv.units_to_velocity(np.ones(bus.n), bus)
    np.testing.assert_allclose(rad_s, 0.229 * 2 * math.pi / 60, rtol=1e-12)
    assert rad_s[0] == pytest.approx(0.02398, abs=1e-5)
    assert np.array_equal(
        cv.velocity_to_units(cv.units_to_velocity(np.arange(bus.n) - 4, bus), bus), np.arange(bus.n) - 4
    )


def test_current_units_to_amperes_to_newton_metres(bus):
    units = np.full(bus.n, 100)
    amperes = cv.units_to_current(units, bus)
    np.testing.assert_allclose(amperes, 0.269, rtol=1e-12)
    torque = cv.current_to_torque(amperes, bus)
    np.testing.assert_allclose(torque, 0.269 * bus.torque_constants, rtol=1e-12)
    assert np.array_equal(cv.torque_to_goal_units(torque, bus), units)


def test_goal_current_rounds_to_the_nearest_unit_and_clamps_to_the_limit(bus):
    quantum = bus.current_unit * bus.torque_constants
    assert np.array_equal(cv.torque_to_goal_units(0.49 * quantum, bus), np.zeros(bus.n))
    assert np.array_equal(cv.torque_to_goal_units(0.51 * quantum, bus), np.ones(bus.n))
    huge = cv.torque_to_goal_units(np.full(bus.n, 1e3), bus)
    assert np.array_equal(huge, cv.current_limit_units(bus))
    assert np.array_equal(cv.torque_to_goal_units(np.full(bus.n, -1e3), bus), -huge)
    # the shoulder-tilt XM540 may draw more than an XM430
    assert huge[1] > huge[0]


def test_non_finite_torque_is_refused(bus):
    torque = np.zeros(bus.n)
    torque[3] = np.nan
    with pytest.raises(ValueError):
        cv.torque_to_goal_units(torque, bus)
