"""Shared fixtures: the robot, its bus settings, an emulated bus on a pty, a started arm."""

import dataclasses
import select
import time

import numpy as np
import pytest

from retouch_console.backend.dynamixel.settings import bus_settings
from retouch_console.backend.emulator.bus_emulator import BusEmulator
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.robot import load_robot

# The SDK's reply allowance on the pty [ms]: generous, because the machine running the tests is
# shared and a busy scheduler can hold a reply back for tens of ms (a real adapter needs 1 ms).
LATENCY_MS = 300.0
# ... and so the bus watchdog must outlast a failed read and its retry [ms]. The register's
# longest (127 × 20 ms): a loaded machine has been seen to hold the host back for over a second
# between two writes, and tests of the watchdog itself age the servo's clock instead of waiting.
WATCHDOG_MS = 2540.0

# A pose with gravity load on the shoulder, elbow and wrist [rad].
POSE = np.array([0.3, 0.5, 0.0, -0.8, 0.0, 0.4, 0.0, 0.2])


@pytest.fixture(scope="session")
def config():
    config = load_robot()
    return dataclasses.replace(
        config, dynamixel=dataclasses.replace(config.dynamixel, bus_watchdog_ms=WATCHDOG_MS)
    )


@pytest.fixture(scope="session")
def bus(config):
    return bus_settings(config)


def make_emulator(config, pose=POSE, **kwargs):
    emulator = BusEmulator(config, **kwargs)
    if emulator.physics is not None and pose is not None:
        emulator.physics.arm.set_angles(pose)
        emulator.physics.publish(emulator.ordered)
    return emulator


@pytest.fixture
def emulator(config):
    return make_emulator(config)


@pytest.fixture
def pty(emulator):
    with PtyBus(emulator) as bus:
        yield bus


@pytest.fixture
def running(config, emulator, pty):
    """A started HardwareArm in current mode (two ticks done), its emulator counts cleared."""
    arm = HardwareArm(config, pty.port, name="follower", latency_timer_ms=LATENCY_MS)
    for _ in range(2):
        reading = arm.read()
        arm.apply(reading.motor_torque)
    assert arm.driver.state == "current"
    settle(pty, arm)
    emulator.reset_counts()
    yield arm
    arm.close()


def settle(pty, *arms):
    """Wait until the emulator has acted on everything ``arms`` (all the pty's hosts) sent:
    writes have no reply, so nothing else says they arrived."""
    # The deadline only bounds a failure: a loaded machine can stall the emulator's thread for seconds.
    assert pty.wait_handled(sum(arm.driver.link.bytes_sent for arm in arms), timeout=60.0)


def quiet(pty, window=0.05, timeout=60.0):
    """Wait until the host has sent nothing for ``window`` s and the emulator acted on all of it
    (for hosts whose byte counts are gone, like an arm closed inside a failing call)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        readable, _, _ = select.select([pty.master], [], [], window)
        if not readable and pty.bytes_handled == pty.bytes_in:
            return
    raise AssertionError("the bus did not fall quiet")


@pytest.fixture
def registers(emulator, pty, running):
    """Registers of the running arm's servos, read once the emulator has caught up."""

    class Registers:
        def goal_current(self):
            settle(pty, running)
            return np.array([s.get("goal_current", signed=True) for s in emulator.ordered])

        def torque(self):
            settle(pty, running)
            return [s.torque_on for s in emulator.ordered]

        def counts(self):
            settle(pty, running)
            return dict(emulator.counts)

    return Registers()
