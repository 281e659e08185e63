"""Four-channel bilateral control with both arms as emulated hardware (SDK -> pty -> emulator ->
MuJoCo), run as fast as the bus allows, against the same run with both arms simulated directly.

The hardware path differs from the simulation by what a real bus adds: goal currents quantized
to 2.69 mA (≈ 6-10 mN·m), velocities read from the servo, and the hold before current mode.
Tolerance: the follower's angles agree within three encoder ticks (3 × 2π/4096 rad) at every
tick, while the push moves the arms by more than 0.3 rad (measured: one or two ticks).
"""

import numpy as np
import pytest
from conftest import LATENCY_MS, make_emulator

from retouch_console.backend.control import BilateralController, ControlParams
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.backend.plants.sim_arm import SimArm

START = np.array([0.1, 0.3, 0.0, -1.0, 0.0, 0.5, 0.0, 0.2])  # rad
TICKS = 300  # 0.6 s at 500 Hz
PUSH = np.array([0.25, 0.3, 0.05, 0.2, 0.02, 0.05, 0.02, 0.0])  # N·m on the leader's joints


def pusher():
    """A hand pushing the leader's joints for the first 0.3 s (counts its own ticks)."""
    calls = [0]

    def hook(arm):
        if calls[0] < TICKS // 2:
            arm.add_joint_force(PUSH)
        calls[0] += 1

    return hook


def run(units, ticks=TICKS):
    params = ControlParams.from_config(units["leader"].config)
    controller = BilateralController(params)
    readings = {name: unit.read() for name, unit in units.items()}
    controller.reset(readings)
    follower = []
    for _ in range(ticks):
        result = controller.step(readings)
        assert result.fault is None
        for name, unit in units.items():
            unit.apply(result.torque_ref[name])
        readings = {name: unit.read() for name, unit in units.items()}
        follower.append(readings["follower"].angle)
    return np.array(follower)


@pytest.mark.slow
def test_bilateral_on_emulated_hardware_matches_the_simulation(config, bus):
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
            name: HardwareArm(config, port, name=name, latency_timer_ms=LATENCY_MS)
            for name, port in ports.items()
        }
        try:
            emulated = run(hardware)
            assert all(arm.driver.retries_used == 0 for arm in hardware.values())
        finally:
            for arm in hardware.values():
                arm.close()

    moved = np.abs(simulated[-1] - START).max()
    assert moved > 0.3  # the push moved the arms ...
    # Both paths report quantized angles, so the gap is a whole number of encoder ticks.
    gap_ticks = np.round(np.abs(emulated - simulated) / bus.tick_position_unit)
    assert gap_ticks.max() <= 3, f"largest gap {gap_ticks.max():.0f} ticks"  # ... the same way on both paths
