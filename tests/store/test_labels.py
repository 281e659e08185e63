"""A curator's edits: labels in the file's attributes, rename with lineage, the trash and undo."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from retouch_console.backend.store.labels import lineage, parse_tags
from retouch_console.errors import RecordingError


def test_labels_are_attributes_and_the_arrays_stay(store, rec):
    name = store.save(rec)
    before = store.load(name)
    store.set_labels(name, "accepted", "clean grasp", parse_tags("grasp, slow, grasp"))
    with h5py.File(store.path(name), "r") as f:
        assert f.attrs["quality"] == b"accepted"  # a plain text attribute the exports filter on
    after = store.load(name)
    assert after.meta.quality == "accepted" and after.meta.notes == "clean grasp"
    assert after.meta.tags == ("grasp", "slow")
    for key, values in before.arrays().items():
        assert np.array_equal(values, after.arrays()[key]), key
    assert store.info(name).meta.quality == "accepted"  # the listing's cache sees the edit
    store.set_labels(name, "unlabelled")
    assert store.load(name).meta.tags == () and store.load(name).meta.notes == ""


def test_a_bad_label_is_refused_and_changes_nothing(store, rec):
    name = store.save(rec)
    with pytest.raises(RecordingError, match="quality must be one of"):
        store.set_labels(name, "great")
    with pytest.raises(RecordingError, match="without commas"):
        store.set_labels(name, "accepted", tags=["x" * 41])
    assert store.load(name).meta.quality == "unlabelled"


def test_rename_keeps_the_children_pointing_at_it(store, rec):
    parent = store.save(rec.with_meta(parent=None, operation="recorded"), "first")
    child = store.save(rec.with_meta(parent="first"), "first-x2")
    store.rename(parent, "good-take")
    assert not store.exists("first") and store.exists("good-take")
    assert store.load(child).meta.parent == "good-take"
    with pytest.raises(RecordingError, match="exists already"):
        store.rename("good-take", child)
    [root] = lineage(store.list())
    assert root.name == "good-take" and [c.name for c in root.children] == [child]


def test_delete_goes_to_the_trash_and_comes_back(store, rec):
    name = store.save(rec)
    data = store.load(name).arrays()
    trashed = store.trash(name)
    assert name not in store.names() and store.trashed() == [trashed]
    store.restore(trashed, name)
    assert store.trashed() == [] and all(
        np.array_equal(v, store.load(name).arrays()[k]) for k, v in data.items()
    )
