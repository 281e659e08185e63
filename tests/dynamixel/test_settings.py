"""The bus settings come from robot.toml: servos per joint and the [dynamixel] table."""

import dataclasses

import pytest

from retouch_console.backend.dynamixel.settings import bus_settings
from retouch_console.errors import ConfigError


def test_servos_follow_the_joints(config, bus):
    assert bus.ids == [j.servo.id for j in config.joints]
    assert [s.joint for s in bus.servos] == config.joint_names
    numbers = {m: facts["model_number"] for m, facts in config.raw["dynamixel"]["models"].items()}
    assert [s.model_number for s in bus.servos] == [numbers[j.servo.model] for j in config.joints]
    assert bus.reg("present_current").address + 10 == bus.reg("present_position").address + 4
    assert bus.name(5) == "servo ID 5 (elbow)"


def test_watchdog_in_units_of_20_ms(bus):
    assert bus.bus_watchdog_units * 20 == pytest.approx(bus.bus_watchdog_ms, abs=10)


def _without(config, key=None, model=None):
    raw = {k: v for k, v in config.raw.items()}
    dyn = dict(raw["dynamixel"])
    if key:
        dyn.pop(key)
    if model:
        dyn["models"] = {k: v for k, v in dyn["models"].items() if k != model}
    raw["dynamixel"] = dyn
    return dataclasses.replace(config, raw=raw)


def test_missing_table_and_keys_are_one_line_errors(config):
    with pytest.raises(ConfigError, match=r"lacks the \[dynamixel\] table"):
        bus_settings(
            dataclasses.replace(config, raw={k: v for k, v in config.raw.items() if k != "dynamixel"})
        )
    with pytest.raises(ConfigError, match="lacks 'baudrate'"):
        bus_settings(_without(config, key="baudrate"))
    with pytest.raises(ConfigError, match="XM540-W270' not in"):
        bus_settings(_without(config, model="XM540-W270"))
