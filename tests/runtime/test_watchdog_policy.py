"""The overrun watchdog guards real arms; a simulated rig counts its misses and runs on."""

from __future__ import annotations

from retouch_console.backend.runtime import RuntimeOptions
from retouch_console.backend.runtime.worker import watchdog_active


def test_watchdog_is_on_exactly_when_a_unit_is_a_real_arm_by_default():
    assert not watchdog_active(RuntimeOptions())
    assert not watchdog_active(RuntimeOptions(ports={"leader": None, "follower": ""}))
    assert watchdog_active(RuntimeOptions(ports={"follower": "/dev/ttyUSB1"}))


def test_an_explicit_choice_wins():
    assert watchdog_active(RuntimeOptions(overrun_watchdog=True))
    assert not watchdog_active(RuntimeOptions(overrun_watchdog=False, ports={"follower": "/dev/ttyUSB1"}))
