"""The loop's typed events: every kind published with increasing numbers, by a headless engine
and through the state board and the loop's process, whatever the words of its messages."""

from __future__ import annotations

import queue
import time

import numpy as np
import pytest
from runtime_helpers import make_engine, run, sideways_script, start_take

from retouch_console.backend.runtime import EventKind, LoopEvent, Phase, Runtime, RuntimeOptions
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Envelope, Mode
from retouch_console.backend.runtime.events import EVENTS_KEPT, EventLog
from retouch_console.backend.runtime.headless import record_take
from retouch_console.backend.runtime.state import TEXT_BYTES, StateBoard, snapshot
from retouch_console.backend.runtime.timing import LoopClock
from retouch_console.backend.runtime.worker import Publisher, drain_commands
from retouch_console.errors import RecordingError, RefusedError

K = EventKind


def kinds(events) -> list[EventKind]:
    return [e.kind for e in events]


def only(events, kind: EventKind) -> LoopEvent:
    found = [e for e in events if e.kind == kind]
    assert len(found) == 1, events
    return found[0]


def assert_numbered(events) -> None:
    numbers = [e.number for e in events]
    assert numbers == list(range(numbers[0], numbers[0] + len(numbers))), numbers


class Replies:
    """A publisher's reply side, kept for the test: (id, ok, text, events) of each reply."""

    def __init__(self) -> None:
        self.items: list[tuple] = []

    def reply(self, ident, ok, text, events=()) -> None:
        self.items.append((ident, ok, text, events))


class SavedLater:
    """A take writer whose finish hands the take over, as the recorder's does: its name comes
    later (the loop's process calls ``engine.saved``)."""

    def __init__(self, writer) -> None:
        self.writer, self.name = writer, None

    def __getattr__(self, attribute):
        return getattr(self.writer, attribute)

    def finish(self, stopped=None):
        self.name = self.writer.finish() if stopped is None else self.writer.finish(stopped)
        return None


def test_an_event_log_numbers_its_events_and_keeps_the_newest():
    log = EventLog(kept=3)
    for k in range(5):
        log.add(K.PHASE, name=f"{k}")
    assert [e.number for e in log.events] == [3, 4, 5] and log.number == 5
    assert [e.name for e in log.since(4)] == ["4"]
    assert LoopEvent.from_row(log.newest.row()) == log.newest
    assert LoopEvent.from_row([1, "no such kind", "", "", "", ""]) is None


def test_a_take_publishes_its_phases_and_its_saved_name_with_increasing_numbers(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    assert engine.events == ()
    start_take(engine)
    run(engine, 0.3)
    engine.handle(c.Stop())
    events = engine.events
    assert events[0].number == 1
    assert_numbered(events)
    assert kinds(events) == [K.PHASE, K.WAITING, K.PHASE, K.TAKE_SAVED, K.PHASE]
    phases = [(e.mode, e.name) for e in events if e.kind == K.PHASE]
    assert phases == [("record", Phase.WAIT_HAND), ("record", Phase.RUN), ("idle", Phase.NONE)]
    saved = only(events, K.TAKE_SAVED)
    assert saved.name == engine.last_saved and store.exists(saved.name)
    assert only(events, K.WAITING).name == "leader"


def test_a_take_the_recorder_saves_later_publishes_saving_then_its_name(config, params, store):
    writers: list[SavedLater] = []

    def takes(*args, **kwargs):
        writers.append(SavedLater(store.begin_take(*args, **kwargs)))
        return writers[-1]

    engine = make_engine(config, params, store, units=("leader", "follower"), takes=takes)
    start_take(engine)
    run(engine, 0.2)
    engine.handle(c.Stop())
    assert kinds(engine.events)[-2:] == [K.PHASE, K.SAVING]
    assert engine.events[-1].mode == "record"
    engine.saved(writers[0].name)  # the recorder's answer, as the loop's process hands it over
    assert engine.events[-1].kind == K.TAKE_SAVED and engine.events[-1].name == writers[0].name
    assert_numbered(engine.events)


def test_a_take_whose_journal_fails_publishes_take_not_saved_with_its_reason(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.1)
    engine.take_failure = "No space left on device"  # what a journal's writer raises on a full disk
    engine.tick()
    assert engine.mode == Mode.IDLE
    lost = engine.events[-1]
    assert lost.kind == K.TAKE_NOT_SAVED and lost.reason == "No space left on device"
    assert lost.text == engine.message  # the line said with it
    engine.not_saved("the recorder could not write it")  # a save that failed later
    assert engine.events[-1].kind == K.TAKE_NOT_SAVED
    assert engine.events[-1].reason == "the recorder could not write it"


def test_a_refusal_no_reply_tells_is_a_refused_event_once_and_a_replied_one_is_its_reply(
    config, params, store
):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    commands: queue.Queue = queue.Queue()
    publisher = Replies()
    bad = c.SetHandTarget("leader", (0.2, 0.0, 0.3), mode="no such mode")
    for k in range(3):  # a drag's moves: the same refusal each time
        commands.put(Envelope(k + 1, bad, reply=False))
    assert drain_commands(commands, engine, publisher)
    refused = only(engine.events, K.REFUSED)
    assert refused.name == "SetHandTarget" and "unknown mode" in refused.reason
    assert refused.text == engine.message
    before = engine.log.number
    commands.put(Envelope(10, c.SetAlpha(2.0)))  # its reply tells it
    commands.put(Envelope(11, c.SetMode(Mode.RECORD)))
    assert drain_commands(commands, engine, publisher)
    (ident, ok, _, events), (ident2, ok2, _, events2) = publisher.items
    assert (ident, ok, events) == (10, False, ())
    assert (ident2, ok2) == (11, True) and kinds(events2) == [K.PHASE, K.WAITING]
    assert kinds(engine.log.since(before)) == [K.PHASE, K.WAITING]  # no REFUSED for the α


def test_a_record_refused_when_the_leader_takes_hold_is_a_refused_event(config, params, store):
    def takes(*args, **kwargs):
        raise RecordingError("the data folder is read-only")

    engine = make_engine(config, params, store, units=("leader", "follower"), takes=takes)
    start_take(engine)
    engine.tick()
    assert engine.mode == Mode.IDLE
    refused = engine.events[-1]
    assert refused.kind == K.REFUSED and refused.name == "record"
    assert refused.reason == "the data folder is read-only"


def test_a_safe_stop_publishes_its_cause_with_the_take_so_far_and_a_reset(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    start_take(engine)
    run(engine, 0.3)
    before = engine.log.number
    engine.trip("test fault")
    events = engine.log.since(before)
    assert kinds(events) == [K.TAKE_SAVED, K.PHASE, K.SAFE_STOP]
    stop = events[-1]
    assert stop.reason == "test fault" and stop.name == engine.last_saved == events[0].name
    with pytest.raises(RefusedError):
        engine.handle(c.Stop())
    assert engine.log.number == stop.number  # a refused command answers, it publishes nothing
    for _ in range(20_000):
        if engine.is_off():
            break
        engine.tick()
    engine.handle(c.ResetSafety())
    assert engine.events[-1].kind == K.SAFETY_RESET
    assert_numbered(engine.events)


@pytest.fixture(scope="module")
def recording(config, params, tmp_path_factory):
    """A 2 s bilateral take and its store."""
    from retouch_console.backend.store import RecordingStore

    store = RecordingStore(tmp_path_factory.mktemp("events") / "data")
    engine = make_engine(config, params, store, units=("leader", "follower"))
    summary = record_take(engine, sideways_script(engine.arms["leader"], 0.03, 0.8, 0.2), 2.0)
    return store, summary.name


def _segment_run(config, params, recording, until: float):
    store, name = recording
    engine = make_engine(config, params, store, units=("follower", "editor"))
    engine.use_recording(store.load(name), name)
    engine.handle(c.SetSegment(1.2, 1.8, 1.0, 0.2))
    engine.handle(c.SetMode(Mode.RETOUCH))
    while not (engine.phase == Phase.RUN and engine.recording_time >= until):
        engine.tick()
    return engine


def test_a_segment_edit_stopped_before_its_segment_publishes_take_discarded(config, params, recording):
    engine = _segment_run(config, params, recording, 0.6)
    before = engine.log.number
    engine.handle(c.Stop())
    assert kinds(engine.log.since(before)) == [K.PHASE, K.TAKE_DISCARDED]
    assert engine.events[-1].reason == "stopped before the segment began"


def test_a_safe_stop_inside_a_segment_publishes_take_discarded_with_it(config, params, recording):
    engine = _segment_run(config, params, recording, 1.4)
    before = engine.log.number
    engine.trip("test fault")
    events = engine.log.since(before)
    assert kinds(events) == [K.TAKE_DISCARDED, K.PHASE, K.SAFE_STOP]
    assert events[-1].reason == "test fault" and events[-1].name == ""


def test_events_and_replies_cross_the_state_board(config, params, store):
    engine = make_engine(config, params, store, units=("leader", "follower"))
    board = StateBoard(engine.n, len(config.links), create=True)
    try:
        publisher = Publisher(board, engine, LoopClock(engine.period, False), False)
        start_take(engine)
        engine.tick()
        publisher.reply(7, True, "recording", engine.events[:2])
        publisher.publish()
        state = snapshot(*board.read_raw(), running=True)
        assert state.events == engine.events
        assert state.phase is Phase.RUN and state.mode is Mode.RECORD
        assert state.replies[-1].events == engine.events[:2]
        # State text too long for the board: the events stay, without their lines
        long = "x" * TEXT_BYTES
        board.write_text({**publisher.text(), "message": long})
        board.end()
        state = snapshot(*board.read_raw(), running=True)
        assert kinds(state.events) == kinds(engine.events) and state.events[-1].text == ""
    finally:
        engine.stop()  # the take's journal ends
        board.close()
        board.unlink()


def _until(runtime: Runtime, predicate, timeout: float = 60.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        state = runtime.state()
        if predicate(state):
            return state
        time.sleep(0.005)
    raise AssertionError(f"timed out: {runtime.state().events}")


def test_the_loops_process_publishes_events_and_replies_carry_theirs():
    with Runtime(RuntimeOptions(paced=False, overrun_watchdog=False)) as runtime:
        known = runtime.state().events
        seen = known[-1].number if known else 0
        reply = runtime.send(c.SetMode(Mode.RECORD), timeout=15.0)
        assert kinds(reply.events) == [K.PHASE, K.WAITING]
        assert [e.number for e in reply.events] == [seen + 1, seen + 2]
        target = runtime.state().hands["leader"] + np.array([0.0, 0.01, 0.0])
        runtime.send(c.SetHandTarget("leader", tuple(target), mode="no such mode"), wait=False)
        state = _until(runtime, lambda s: s.events and s.events[-1].kind == K.REFUSED)
        assert state.events[-1].name == "SetHandTarget"
        runtime.emergency_stop("test stop")
        state = _until(runtime, lambda s: any(e.kind == K.SAFE_STOP for e in s.events))
        stop = only(state.events, K.SAFE_STOP)
        assert stop.reason == "test stop"
        assert_numbered(state.events)
        assert len(state.events) <= EVENTS_KEPT
