"""A real arm's bus unplugged mid-take, in the console.

The follower is a hardware unit on the bus emulator's pseudo-terminal (dynamixel-sdk -> pty ->
emulator -> MuJoCo), the leader and editor are simulated. A Record take runs (the leader's
handle dragged), then the follower's bus is unplugged, two ways: the cable cut (the emulator's
fault injection: every servo silent, deaf and mute) and the adapter pulled out (the line's far
end closes: the host's port fails with EIO). Checked: a safe stop naming the follower; torque
off (the host sends torque off; servos that cannot hear it stop themselves by their bus
watchdog); the take so far saved as a recording marked incomplete, shown in the console; one
message saying all of it; the console running on.

The loop runs unpaced with the overrun watchdog off, as ``tests/runtime/test_hardware_units.py``
does: a pty round trip takes 2.5-3.3 ms on this machine, over the 2 ms period, so a paced loop
would trip the overrun watchdog before anything else (docs/hardware.md). The servos' bus watchdog
is set to its longest (2.54 s, a copy of the robot folder) so that a loaded machine holding the
host back cannot trip it before the unplug.
"""

from contextlib import contextmanager

import numpy as np
import pytest

from retouch_console.backend.dynamixel import protocol as p
from retouch_console.backend.emulator.bus_emulator import BusEmulator
from retouch_console.backend.emulator.pty_bus import PtyBus
from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.store import RecordingStore
from retouch_console.robot import load_robot
from retouch_console.ui.access import open_server
from retouch_console.ui.app import ConsoleApp
from tests.runtime.test_hardware_units import LATENCY_MS, robots_with_the_test_watchdog
from tests.ui.conftest import profile_for, wait_for
from tests.waiting import wait_until


@pytest.fixture(scope="module")
def robots(tmp_path_factory):
    """The robot folders with the long bus watchdog, for this process and the loop's."""
    with pytest.MonkeyPatch.context() as patch:
        robots = robots_with_the_test_watchdog(tmp_path_factory.mktemp("robots"))
        patch.setenv("RETOUCH_ROBOTS_DIR", str(robots))
        yield load_robot()


@contextmanager
def hardware_console(root, port: str, config):
    """A console whose follower is the arm on ``port`` (no update thread: the test runs frames)."""
    runtime = Runtime(
        RuntimeOptions(
            data_root=str(root),
            paced=False,
            profile=profile_for(config),
            overrun_watchdog=False,
            ports={"follower": port},
            latency_ms=LATENCY_MS,
        )
    )
    runtime.start()
    server = open_server("127.0.0.1", 0, None)
    try:
        yield ConsoleApp(runtime, RecordingStore(root), server, config)
    finally:
        server.stop()
        runtime.stop()


@pytest.mark.slow
@pytest.mark.parametrize("unplug", ["cable", "adapter"])
def test_a_bus_unplugged_mid_take_stops_safely_keeps_the_take_and_says_so_once(robots, tmp_path, unplug):
    config = robots
    emulator = BusEmulator(config)
    emulator.physics.arm.set_angles(home_pose(config))  # where the simulated leader starts
    emulator.physics.publish(emulator.ordered)
    with PtyBus(emulator) as pty, hardware_console(tmp_path / "data", pty.port, config) as app:
        assert f"follower: hardware {pty.port}" in app.state.backend
        assert app.record().ok
        handle = app.scene.handle
        assert app.move_hand(handle.position + np.array([0.02, 0.0, -0.01]), handle.wxyz).ok
        state = wait_for(
            app, lambda s: s.mode == Mode.RECORD and s.phase == "run" and s.mode_time >= 0.3, what="the take"
        )
        recorded, before, told = state.mode_time, state.last_saved, len(app.events.items)
        sent = len(emulator.log)

        if unplug == "cable":
            emulator.inject(silent=set(emulator.servos))
        else:
            pty.unplug()
        state = wait_for(
            app,
            lambda s: s.safety.state == "off" and s.last_saved != before and len(app.events.items) > told,
            what="the safe stop and the take's save",
        )

        # One message says what happened: the safe stop, why, and the take kept.
        name = state.last_saved
        said = app.events.items[told:]
        assert len(said) == 1, said
        level, message = said[0]
        assert level == "stop" and message.startswith("safe stop: follower: ")
        cause = "no servo answered" if unplug == "cable" else "the adapter was unplugged"
        assert cause in message and f"saved as '{name}', marked incomplete" in message
        # The take so far: a recording marked incomplete, at least as long as it had run, shown.
        take = app.store.load(name)
        assert take.meta.incomplete and take.meta.backend == "hardware" and cause in take.meta.outcome
        assert take.duration >= recorded and np.all(np.isfinite(take.command.angle))
        assert app.loaded.name == name and name in app.recording_names
        # Torque off: where the line is still there the host sends it, and from then on nothing
        # else (no goal current); servos that cannot hear it stop themselves by their bus watchdog.
        if unplug == "cable":
            off = (p.INSTRUCTION_NAMES[p.SYNC_WRITE], emulator.bus.reg("torque_enable").address)
            since = [(kind, address) for kind, _, address in emulator.log[sent:]]
            assert off in since
            assert set(since[since.index(off) :]) == {off}

        def stopped() -> bool:
            emulator.advance(emulator.bus.period)  # time passes on the bus (nobody ticks it now)
            return all(s.watchdog_tripped for s in emulator.ordered)

        wait_until(stopped, what="every servo's bus watchdog")
        assert not np.any(emulator.physics.torque)
        # The console runs on: frames, the take can be looked at; Reset safety names the remedy.
        assert app.runtime.running
        app.frame()
        assert app.select(name).ok and app.scrub(0.5 * take.duration).ok
        outcome = app.reset_safety()
        assert not outcome.ok and "restart" in outcome.message
        assert app.state.safety.state == "off" and app.runtime.running
