"""The Library tab through the console's Python side: labels, rename, trash and undo, search, speed."""

from retouch_console.tools.synthetic import synthetic_recording
from retouch_console.ui.library import Query, filtered
from tests.ui.conftest import settle


def test_label_rename_delete_and_undo(console, take):
    settle(console)
    library = console.library
    assert console.select(take).ok
    assert library.set_quality("accepted").ok
    assert console.store.info(take).meta.quality == "accepted"
    assert "✔" in library.listing.content
    assert library.save_labels("grasp, slow", "a clean one").ok
    assert console.store.load(take).meta.tags == ("grasp", "slow")
    assert library.rename("clean-take").ok and console.loaded.name == "clean-take"
    assert library.delete().ok and "clean-take" not in console.recording_names
    assert library.undo_delete().ok and console.loaded.name == "clean-take"
    meta = console.store.load("clean-take").meta
    assert meta.quality == "accepted" and meta.notes == "a clean one"
    assert not library.undo_delete().ok  # nothing left to undo: refused, nothing changes
    outcome = library.rename("clean.h5")  # a name given with the file's suffix is the name without it
    assert outcome.ok and console.loaded.name == "clean" and "'clean'" in outcome.message
    assert library.name.value == "clean"
    assert library.rename(take).ok  # the other tests use the name


def test_a_watcher_cannot_edit(console, take):
    settle(console)
    console.arbiter.connect(931)
    console.arbiter.connect(932)
    console.arbiter.take(931)
    outcome = console.library.set_quality("rejected", 932)
    assert not outcome.ok and "Take control" in outcome.message
    console.arbiter.disconnect(931)
    console.arbiter.disconnect(932)


def test_search_and_sort_over_many_recordings(tmp_path):
    from retouch_console.backend.store import RecordingStore

    store = RecordingStore(tmp_path)
    base = synthetic_recording(50, seed=3)
    for k in range(200):  # the 1,000-recording figure is `bench library`'s
        store.save(base.with_meta(created=f"2026-01-01T00:{k // 60:02d}:{k % 60:02d}Z"), f"take-{k:04d}")
    store.set_labels("take-0007", "accepted", tags=["grasp"])
    infos = store.list()
    assert len(infos) == 200
    assert [i.name for i in filtered(infos, Query(quality="accepted"))] == ["take-0007"]
    assert [i.name for i in filtered(infos, Query(text="GRASP"))] == ["take-0007"]
    middle = "2026-01-01T00:01:30Z"  # neither the newest nor the oldest
    store.save(base.with_meta(operation="sped-up", parent="take-0003", created=middle), "fast-one")
    infos = store.list()
    assert [i.name for i in filtered(infos, Query(text="sped-up"))] == ["fast-one"]  # by origin
    assert {i.name for i in filtered(infos, Query(text="take-0003"))} == {"take-0003", "fast-one"}  # parent
    assert filtered(infos, Query(sort="newest"))[0].name == "take-0199"
    assert filtered(infos, Query(sort="oldest"))[0].name == "take-0000"
