"""The e-stop's own line: a press is taken once, before any queued command, and the very next
tick is a safe stop; through the door it needs no queue, no lock and no reply."""

import queue

import pytest
from runtime_helpers import make_engine, run, start_take

from retouch_console.backend.runtime import Runtime, RuntimeOptions
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.estop import REASON_BYTES, EmergencyLine
from retouch_console.backend.runtime.safety import OK, STOPPING
from retouch_console.backend.runtime.worker import drain_commands, take_emergency_stop
from tests.waiting import wait_until


def test_a_press_is_taken_once_with_its_reason():
    line = EmergencyLine()
    assert line.taken() is None and line.presses == 0
    line.press("by client 3")
    assert line.taken() == "by client 3"
    assert line.taken() is None  # taken: the loop trips once per press
    line.press("first")
    line.press("second")  # two presses before a look: one safe stop, the latest reason
    assert line.taken() == "second" and line.presses == 3


def test_any_text_is_a_press_never_an_error():
    line = EmergencyLine()
    line.press("é" * REASON_BYTES)  # cut inside a character: still text
    taken = line.taken()
    assert taken is not None and taken.startswith("é") and len(taken.encode()) <= REASON_BYTES
    line.press("")
    assert line.taken() == "emergency stop"


class Replies:
    def reply(self, *args, **kwargs):
        pass


def test_a_press_goes_before_every_queued_command_and_trips_at_once(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.05)
    commands = queue.Queue()
    for _ in range(50):  # a burst queued before the press
        commands.put(c.Envelope(0, c.SetAlpha(0.5), reply=False))
    line = EmergencyLine()
    line.press("operator")
    seen = []
    handle = engine.handle

    def handled(command):
        seen.append(engine.safety.state)
        return handle(command)

    engine.handle = handled
    drain_commands(commands, engine, Replies(), line)
    # the safe stop started before the first queued command was applied
    assert seen and seen[0] == STOPPING and engine.safety.reason == "operator"


def test_the_next_tick_after_a_look_is_a_safe_stop(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    run(engine, 0.02)
    line = EmergencyLine()
    take_emergency_stop(line, engine)
    assert engine.safety.state == OK  # no press: nothing happens
    line.press("operator")
    take_emergency_stop(line, engine)
    assert engine.safety.state == STOPPING and engine.safety.reason == "operator"
    engine.tick()
    assert engine.safety.state == STOPPING  # the tick after the look damps


@pytest.mark.slow
def test_the_door_stops_the_loop_without_the_queue(tmp_path):
    runtime = Runtime(RuntimeOptions(data_root=str(tmp_path), paced=False, overrun_watchdog=False))
    assert not runtime.emergency_stop("before the start")  # no loop takes it
    runtime.start()
    try:
        assert runtime.emergency_stop("by the test")
        wait_until(lambda: runtime.state().safety.state != OK, what="the safe stop")
        assert runtime.state().safety.reason == "by the test"
    finally:
        runtime.stop()
