"""Four-channel bilateral control with both arms as emulated hardware (SDK -> pty -> emulator ->
MuJoCo), run as fast as the bus allows, against the same run with both arms simulated directly.

The hardware path differs from the simulation by what a real bus adds: goal currents quantized
to 2.69 mA (≈ 6-10 mN·m), velocities read from the servo, and the hold before current mode.
Tolerance: the follower's angles agree within three encoder ticks (3 × 2π/4096 rad) at every
tick, while the push moves the arms by more than 0.3 rad (measured: one or two ticks).

What must hold on any machine: every tick's read delivered the servos' state (no failed tick,
which would repeat the last reading and send zero current) and the trajectories match. A read
retried inside its tick is the protocol working as designed on a loaded machine (a reply held
back beyond the allowance by the scheduler), so retries are counted, not failed on: one
corrupt reply is injected mid-push on the follower's bus to show that a retried read leaves
the trajectory as it is.
"""

import numpy as np
import pytest
from conftest import WATCHDOG_MS, make_emulator

from retouch_console.backend.control import BilateralController, ControlParams
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.backend.plants.sim_arm import SimArm

START = np.array([0.1, 0.3, 0.0, -1.0, 0.0, 0.5, 0.0, 0.2])  # rad
TICKS = 300  # 0.6 s at 500 Hz
# The SDK's reply allowance [ms]: nothing here waits for it (no reply is dropped), so it can be
# long; a read and its retry still fit in the bus watchdog.
REPLY_ALLOWANCE_MS = 1000.0
assert 2 * REPLY_ALLOWANCE_MS < WATCHDOG_MS
#: The follower's read after which its next reply is corrupted (mid-push, not a status poll's).
CORRUPT_AFTER_READ = 101
PUSH = np.array([0.25, 0.3, 0.05, 0.2, 0.02, 0.05, 0.02, 0.0])  # N·m on the leader's joints


def pusher():
    """A hand pushing the leader's joints for the first 0.3 s (counts its own ticks)."""
    calls = [0]

    def hook(arm):
        if calls[0] < TICKS // 2:
            arm.add_joint_force(PUSH)
        calls[0] += 1

    return hook


def run(units, ticks=TICKS, after_read=None):
    """The follower's angles [rad] (ticks, n); ``after_read(name, unit)`` after every read."""
    params = ControlParams.from_config(units["leader"].config)
    controller = BilateralController(params)

    def read_all():
        readings = {}
        for name, unit in units.items():
            readings[name] = unit.read()
            if after_read is not None:
                after_read(name, unit)
        return readings

    readings = read_all()
    controller.reset(readings)
    follower = []
    for _ in range(ticks):
        result = controller.step(readings)
        assert result.fault is None
        for name, unit in units.items():
            unit.apply(result.torque_ref[name])
        readings = read_all()
        follower.append(readings["follower"].angle)
    return np.array(follower)


@pytest.mark.slow
def test_bilateral_on_emulated_hardware_matches_the_simulation(config, bus):
    assert CORRUPT_AFTER_READ % bus.status_poll_ticks  # the next reply is a tick read's, not a poll's
    sim = {name: SimArm(config, noise_std=0.0) for name in ("leader", "follower")}
    for arm in sim.values():
        arm.set_angles(START)
    sim["leader"].add_hook(pusher())
    simulated = run(sim)

    emulators = {name: make_emulator(config, pose=START) for name in ("leader", "follower")}
    emulators["leader"].physics.arm.add_hook(pusher())
    with PtyBus(emulators["leader"]) as leader_bus, PtyBus(emulators["follower"]) as follower_bus:
        ports = {"leader": leader_bus.port, "follower": follower_bus.port}
        hardware = {
            name: HardwareArm(config, port, name=name, latency_timer_ms=REPLY_ALLOWANCE_MS)
            for name, port in ports.items()
        }
        failed = []  # (unit, tick) of every read that failed even after its retry

        def check(name, arm):
            if arm.driver.failed_ticks:
                failed.append((name, arm.driver.ticks))
            if name == "follower" and arm.driver.ticks == CORRUPT_AFTER_READ:
                emulators[name].inject(corrupt_replies=1)  # the next tick's read is retried

        try:
            emulated = run(hardware, after_read=check)
            retries = {name: arm.driver.retries_used for name, arm in hardware.items()}
        finally:
            for arm in hardware.values():
                arm.close()
    print(f"reads retried inside their tick: {retries}")
    assert failed == [], f"failed reads (unit, tick): {failed}; retries {retries}"
    assert retries["follower"] >= 1  # the injected one (more on a busy machine)

    moved = np.abs(simulated[-1] - START).max()
    assert moved > 0.3  # the push moved the arms ...
    # Both paths report quantized angles, so the gap is a whole number of encoder ticks.
    gap_ticks = np.round(np.abs(emulated - simulated) / bus.tick_position_unit)
    assert gap_ticks.max() <= 3, f"largest gap {gap_ticks.max():.0f} ticks"  # ... the same way on both paths
