"""What a person may put into the data folder by hand: the listing shows every ``*.h5`` as a
recording or as unreadable with a one-line reason, never fails, and never opens anything but a
regular file (a FIFO would block it for ever). A name given with ``.h5`` is the name without it.
"""

from __future__ import annotations

import os

import pytest

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.journal import JOURNAL_SUFFIX
from retouch_console.cli import main
from retouch_console.errors import RecordingError


@pytest.fixture
def odd_folder(store, rec, tmp_path) -> RecordingStore:
    store.save(rec, "take")
    root = store.root
    (root / "my take (copy).h5").write_bytes((root / "take.h5").read_bytes())
    (root / "x.h5.h5").write_bytes((root / "take.h5").read_bytes())
    os.mkfifo(root / "zz.h5")
    (root / "folder.h5").mkdir()
    outside = tmp_path / "outside.h5"
    outside.write_bytes((root / "take.h5").read_bytes())
    (root / "away.h5").symlink_to(outside)
    return store


def test_the_listing_shows_every_odd_file_as_unreadable_with_its_reason(odd_folder, never_blocks):
    infos = {info.name: info for info in odd_folder.list()}
    assert set(infos) == {"take", "my take (copy)", "x.h5", "zz", "folder", "away"}
    assert infos["take"].error is None and infos["take"].n_samples == 200
    assert "not a valid recording name" in infos["my take (copy)"].error
    assert "not a valid recording name" in infos["x.h5"].error
    assert "a FIFO" in infos["zz"].error and "not a regular file" in infos["zz"].error
    assert "a folder" in infos["folder"].error
    assert "resolves outside the data folder" in infos["away"].error
    assert all("\n" not in info.error for info in infos.values() if info.error)


def test_list_command_ends_well_and_counts_the_unreadable(odd_folder, capsys, never_blocks):
    assert main(["list", "--data-dir", str(odd_folder.root)]) == 0
    out = capsys.readouterr().out
    assert out.strip().splitlines()[-1] == f"6 recordings in {odd_folder.root}, 5 unreadable"
    assert "my take (copy)" in out and "zz" in out


def test_a_store_opened_beside_a_fifo_journal_does_not_wait_on_it(store, never_blocks):
    store.journal_dir.mkdir()
    os.mkfifo(store.journal_dir / f"x{JOURNAL_SUFFIX}")
    opened = RecordingStore(store.root)
    assert any("a FIFO" in p for p in opened.problems), opened.problems


def test_a_name_given_with_h5_is_the_name_without_it(store, rec):
    assert store.save(rec, "first.h5") == "first"
    assert store.rename("first", "x.h5") == "x"
    assert [info.name for info in store.list()] == ["x"]
    assert store.load("x.h5").meta.name == "x"
    with pytest.raises(RecordingError, match="not a valid recording name"):
        store.save(rec, "y.h5.h5")  # would list as 'y.h5', which names another file
