"""One selection in the console reads its recording's file once: the console's own load is
what the loop is handed (the loop's process reads no file), and Play replays it."""

from __future__ import annotations

from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.store import store as store_module
from retouch_console.backend.store.store import RecordingStore
from retouch_console.tools.synthetic import synthetic_recording
from tests.ui.conftest import settle, wait_for


def count_reads(monkeypatch) -> tuple[list[str], list[str]]:
    """Every ``RecordingStore.load`` (any store of this process: the console's, the door's)
    by name, and every read of a recording's rows from its file, by path."""
    loads, reads = [], []
    load, read = RecordingStore.load, store_module.read_h5

    def counted_load(self, name, *args, **kwargs):
        loads.append(name)
        return load(self, name, *args, **kwargs)

    def counted_read(path, *args, **kwargs):
        reads.append(str(path))
        return read(path, *args, **kwargs)

    monkeypatch.setattr(RecordingStore, "load", counted_load)
    monkeypatch.setattr(store_module, "read_h5", counted_read)
    return loads, reads


def test_one_selection_reads_its_file_once_and_play_replays_it(console, take, monkeypatch):
    settle(console)
    loads, reads = count_reads(monkeypatch)
    assert console.select(take).ok
    assert loads == [take]
    assert reads == [str(console.store.path(take))]
    assert console.runtime.state().recording == take
    assert console.loaded.recording is not None
    del loads[:], reads[:]
    assert console.play().ok
    wait_for(console, lambda s: s.mode == Mode.PLAY and s.phase == "run", what="play to run")
    wait_for(console, lambda s: s.mode == Mode.IDLE, what="play to end")
    assert loads == [] and reads == []  # Play reads nothing more


def test_a_safe_stop_hands_the_shown_recording_over_without_reading_it_again(console, take, monkeypatch):
    """During a safe stop the loop takes no selection; the reset hands over the one shown."""
    settle(console)
    other = "synthetic-wander"
    if not console.store.exists(other):
        console.store.save(synthetic_recording(300, seed=11), other)
    console.refresh_recordings(None)
    assert console.select(take).ok
    assert console.emergency_stop().ok
    wait_for(console, lambda s: s.safety.state == "off", what="torque off")
    loads, reads = count_reads(monkeypatch)
    assert console.select(other).ok  # shown; the loop takes it at the reset
    assert console.runtime.state().recording == take
    assert console.reset_safety().ok
    assert console.runtime.state().recording == other
    assert loads == [other] and len(reads) == 1
    settle(console)
