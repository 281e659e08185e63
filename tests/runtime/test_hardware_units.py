"""Units on real arms: the follower (or leader) as emulated hardware on a pty (SDK -> pty ->
bus emulator -> MuJoCo), driven by the engine as fast as the bus allows."""

import dataclasses
import select
import time

import numpy as np
import pytest
from waiting import wait_until

from retouch_console.backend.emulator.bus_emulator import BusEmulator
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.plants.hardware_arm import open_hardware_units
from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.headless import make_engine, record_take, replay, script_for
from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.store import RecordingStore
from retouch_console.cli import main
from retouch_console.errors import ConfigError, RefusedError

# The SDK's reply allowance [ms] and the bus watchdog [ms]: generous, the test machine is shared
# (the watchdog at the register's longest, 127 × 20 ms: a loaded machine can hold the host back
# for over a second).
LATENCY_MS = 300.0
WATCHDOG_MS = 2540.0
EASE_IN = 0.3  # s: a short ease-in keeps the run short


@pytest.fixture(scope="module")
def hw_config():
    from retouch_console.robot import load_robot

    config = load_robot()
    dynamixel = dataclasses.replace(config.dynamixel, bus_watchdog_ms=WATCHDOG_MS)
    safety = dataclasses.replace(config.safety, ease_in_seconds=EASE_IN)
    return dataclasses.replace(config, dynamixel=dynamixel, safety=safety)


@pytest.fixture
def bus(hw_config):
    """An emulated arm at the home pose on a pty; its physics advances with the host's ticks."""
    emulator = BusEmulator(hw_config)
    emulator.physics.arm.set_angles(home_pose(hw_config))
    emulator.physics.publish(emulator.ordered)
    with PtyBus(emulator) as pty:
        yield emulator, pty


def quiet(pty, window=0.05, timeout=60.0):
    """Wait until the host has sent nothing for ``window`` s and the emulator acted on all of it."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        readable, _, _ = select.select([pty.master], [], [], window)
        if not readable and pty.bytes_handled == pty.bytes_in:
            return
    raise AssertionError("the bus did not fall quiet")


@pytest.fixture(scope="module")
def take(hw_config, tmp_path_factory):
    """A 1 s bilateral take in the simulation (the leader's hand on the 'reach' script)."""
    store = RecordingStore(tmp_path_factory.mktemp("hw"))
    engine = make_engine(hw_config, store, ("leader", "follower"))
    script = script_for("reach", engine.arms["leader"].hand_pose()[0], 1.0)
    summary = record_take(engine, script, 1.0)
    return store, summary.name


def test_motion_copying_with_an_emulated_hardware_follower(hw_config, bus, take):
    emulator, pty = bus
    store, name = take
    recording = store.load(name, hw_config.joint_names)
    hardware = open_hardware_units(hw_config, {"follower": pty.port}, latency_timer_ms=LATENCY_MS)
    try:
        engine = make_engine(hw_config, store, ("follower",), save_play=True, hardware=hardware)
        assert engine.rig.describe() == f"follower: hardware {pty.port}"
        start = emulator.physics.arm.angle
        out = replay(engine, Mode.PLAY, recording, name, paced=False)
        assert out.safety is None, out.safety
        assert hardware["follower"].driver.state == "current"
    finally:
        for unit in hardware.values():
            unit.close()
    quiet(pty)
    assert not any(s.torque_on for s in emulator.ordered)  # torque off at the end

    goal = recording.command.angle[-1]
    moved = np.abs(recording.command.angle - recording.command.angle[0]).max()
    assert moved > 0.05  # rad: the recording goes somewhere ...
    final = emulator.physics.arm.angle
    assert np.abs(final - goal).max() < 0.5 * np.abs(start - goal).max()  # ... the arm followed it
    assert out.tracking_rms.max() < 0.2 * moved  # measured: 0.04 rad rms over a 0.45 rad motion
    copy = store.load(out.name)
    assert copy.meta.backend == "hardware" and copy.meta.parent == name


def test_a_real_leader_takes_no_hand_command_and_shows_its_pose(hw_config, bus, store_root):
    emulator, pty = bus
    hardware = open_hardware_units(hw_config, {"leader": pty.port}, latency_timer_ms=LATENCY_MS)
    try:
        engine = make_engine(hw_config, RecordingStore(store_root), ("leader", "follower"), hardware=hardware)
        assert "leader" not in engine.rig.hands and "follower" not in engine.rig.hands
        with pytest.raises(RefusedError, match=f"leader is a real arm \\(hardware {pty.port}\\)"):
            engine.handle(c.SetHandTarget("leader", (0.2, 0.0, 0.3)))
        for _ in range(5):
            engine.tick()
        assert engine.safety.reason is None
        # Link poses from forward kinematics of the measured angles, as a simulated arm shows them.
        unit = hardware["leader"]
        shell = SimArm(hw_config, noise_std=0.0)
        shell.set_angles(unit.angle)
        positions, quats = unit.link_poses()
        expected_pos, expected_quat = shell.link_poses()
        assert positions.shape == expected_pos.shape and np.allclose(positions, expected_pos, atol=1e-9)
        assert np.allclose(quats, expected_quat, atol=1e-9)
        assert np.allclose(unit.data.site_xpos[unit.hand_site], shell.hand_pose()[0], atol=1e-9)
        # A safe stop leaves the real arm limp until safety is reset.
        engine.handle(c.EmergencyStop("test"))
        for _ in range(int(1.0 / engine.period)):
            engine.tick()
        assert unit.off
        quiet(pty)
        assert not any(s.torque_on for s in emulator.ordered)
    finally:
        for u in hardware.values():
            u.close()


@pytest.fixture
def store_root(tmp_path):
    return tmp_path / "recordings"


def test_a_port_for_a_unit_the_run_does_not_use_is_refused(hw_config):
    with pytest.raises(ConfigError, match="leave out its port"):
        make_engine(hw_config, None, ("follower",), hardware={"editor": object()})


def test_a_bad_port_is_one_error_line(tmp_path, capsys):
    code = main(
        ["record", "--seconds", "0.1", "--follower", str(tmp_path / "ttyNONE"), "--data-dir", str(tmp_path)]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: cannot open") and "ttyNONE" in err[0]


def test_copy_refuses_a_leader_port(tmp_path, take, capsys):
    store, name = take
    code = main(["copy", name, "--leader", "/dev/ttyUSB0", "--data-dir", str(store.root)])
    assert code == 2
    assert "copy does not use the leader: leave out --leader" in capsys.readouterr().err


def robots_with_the_test_watchdog(root):
    """A copy of the robot folders whose bus watchdog is :data:`WATCHDOG_MS` (for a loop process,
    which loads its robot by name): a loop held back on a loaded machine must not trip it."""
    import re
    import shutil

    from retouch_console.robot import robot_dir

    shutil.copytree(robot_dir("crane_x7"), root / "crane_x7")
    toml = root / "crane_x7" / "robot.toml"
    line = f"bus_watchdog_ms = {WATCHDOG_MS:g}"
    text, count = re.subn(r"^bus_watchdog_ms = [0-9.]+", line, toml.read_text(), flags=re.M)
    assert count == 1
    toml.write_text(text)
    return root


@pytest.mark.slow
def test_the_loop_process_opens_the_real_arm_and_switches_it_off_on_stop(bus, tmp_path, monkeypatch):
    from retouch_console.backend.runtime import Runtime, RuntimeOptions, SetHandTarget

    monkeypatch.setenv("RETOUCH_ROBOTS_DIR", str(robots_with_the_test_watchdog(tmp_path / "robots")))
    emulator, pty = bus
    options = RuntimeOptions(
        data_root=str(tmp_path / "data"),
        overrun_watchdog=False,
        ports={"leader": pty.port},
        latency_ms=LATENCY_MS,
    )
    runtime = Runtime(options)
    runtime.start()
    try:
        state = runtime.state()
        assert state.backend == f"leader: hardware {pty.port}, follower: simulation, editor: simulation"
        assert state.link_poses["leader"][0].shape == (len(state.link_names), 3)
        assert state.units["leader"].angle.shape == (8,)
        # Opened in the loop's process, holding (the emulator's thread applies the write when it runs).
        wait_until(lambda: any(s.torque_on for s in emulator.ordered), what="torque on")
        units = round(WATCHDOG_MS / 20.0)  # the copy's watchdog reached the servos (current mode)
        wait_until(lambda: all(s.get("bus_watchdog") == units for s in emulator.ordered), what="the watchdog")
        with pytest.raises(RefusedError, match="leader is a real arm"):
            runtime.send(SetHandTarget("leader", (0.2, 0.0, 0.3)), timeout=15.0)
    finally:
        runtime.stop()
    quiet(pty)
    assert not any(s.torque_on for s in emulator.ordered)
