"""The store: names, atomic never-overwriting saves, metadata-only listing, speed-up lineage."""

from __future__ import annotations

import dataclasses
import shutil

import h5py
import numpy as np
import pytest

from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.h5file import ALOHA_LINKS, write_h5
from retouch_console.backend.store.paths import DATA_DIR_ENV, default_data_dir, resolve_data_dir
from retouch_console.errors import RecordingError


def test_save_then_load_is_exact(store, rec, same_data):
    name = store.save(rec, "demo")
    assert name == "demo"
    back = store.load("demo")
    same_data(rec, back)
    assert back.meta == rec.meta.with_(name="demo")


def test_save_never_overwrites(store, rec):
    store.save(rec, "demo")
    before = store.path("demo").read_bytes()
    with pytest.raises(RecordingError, match="demo.h5: already exists; nothing was overwritten"):
        store.save(rec.with_meta(outcome="other"), "demo")
    assert store.path("demo").read_bytes() == before
    first, second = store.save(rec), store.save(rec)  # automatic names: a fresh one each time
    assert first != second and second == f"{first}-2"


def test_invalid_data_is_never_written(store, rec):
    angle = rec.follower.angle.copy()
    angle[3, 2] = np.inf
    units = {**rec.units, "follower": dataclasses.replace(rec.follower, angle=angle)}
    with pytest.raises(RecordingError, match=r"^bad: 'units/follower/angle' contains NaN or inf"):
        store.save(dataclasses.replace(rec, units=units), "bad")
    assert list(store.root.iterdir()) == []


def test_a_failing_write_publishes_nothing(store, rec, monkeypatch):
    import retouch_console.backend.store.store as store_module

    def broken_write(path, recording):
        path.write_bytes(b"half a file")
        raise OSError("disk full")

    monkeypatch.setattr(store_module, "write_h5", broken_write)
    with pytest.raises(RecordingError, match="never.h5: cannot write \\(disk full\\)"):
        store.save(rec, "never")
    assert list(store.root.iterdir()) == []


@pytest.mark.parametrize(
    "name", ["../escape", "/etc/passwd", "a/b", "", ".hidden", "x" * 200, "a..b", "sp ace"]
)
def test_names_cannot_reach_outside_the_folder(store, rec, name):
    with pytest.raises(RecordingError, match="not a valid recording name"):
        store.save(rec, name)
    with pytest.raises(RecordingError, match="not a valid recording name"):
        store.load(name)


def test_a_symlink_out_of_the_folder_is_refused(store, rec, tmp_path):
    outside = tmp_path / "outside.h5"
    write_h5(outside, rec)
    (store.root / "link.h5").symlink_to(outside)
    with pytest.raises(RecordingError, match="resolves outside the data folder"):
        store.load("link")


def test_name_may_carry_the_suffix(store, rec):
    store.save(rec, "demo")
    assert store.load("demo.h5").meta.name == "demo"


def test_load_checks_the_robots_joints(store, rec):
    store.save(rec, "demo")
    with pytest.raises(RecordingError, match="recorded for joints"):
        store.load("demo", joint_names=rec.joint_names[:-1])
    assert store.load("demo", joint_names=rec.joint_names).joint_names == rec.joint_names


def test_data_folder_flag_then_environment_then_default(monkeypatch, tmp_path):
    monkeypatch.setenv(DATA_DIR_ENV, str(tmp_path / "env"))
    assert resolve_data_dir(tmp_path / "flag") == tmp_path / "flag"
    assert resolve_data_dir(None) == tmp_path / "env"
    monkeypatch.delenv(DATA_DIR_ENV)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert resolve_data_dir(None) == default_data_dir() == tmp_path / "xdg" / "retouch-console" / "recordings"
    assert RecordingStore().root.is_dir()


def test_speed_up_makes_a_new_recording_with_lineage(store, rec, same_data):
    store.save(rec, "take")
    original = store.path("take").read_bytes()
    name = store.speed_up("take", 3)
    assert name == "take-x3"
    fast = store.load(name)
    assert store.path("take").read_bytes() == original  # the original is never modified
    assert fast.meta.operation == "sped-up" and fast.meta.parent == "take"
    assert fast.meta.speed_factor == rec.meta.speed_factor * 3
    assert fast.rate == rec.rate and fast.n_samples == len(rec.time[::3])
    np.testing.assert_array_equal(fast.command.angle, rec.command.angle[::3])
    np.testing.assert_array_equal(fast.command.velocity, rec.command.velocity[::3] * 3)
    np.testing.assert_array_equal(
        fast.units["editor"].reaction_torque, rec.units["editor"].reaction_torque[::3]
    )
    np.testing.assert_allclose(np.diff(fast.time), 1 / rec.rate)
    again = store.load(store.speed_up(name, 1.5))
    assert again.meta.parent == name and again.meta.speed_factor == pytest.approx(rec.meta.speed_factor * 4.5)
    with pytest.raises(RecordingError):
        store.speed_up("missing", 2)


def _template_with_unreadable_arrays(folder, rec):
    """A valid recording whose every dataset lives in an external raw file that is then deleted:
    its attributes and shapes read fine, but reading any array fails."""
    path, raw = folder / "template.h5", folder / "raw.bin"
    write_h5(path, rec)
    with h5py.File(path, "a") as f:
        offset = 0
        for key, values in rec.arrays().items():
            del f[key]
            f.create_dataset(
                key, shape=values.shape, dtype="f8", external=[(str(raw), offset, values.nbytes)]
            )
            f[key][...] = values
            offset += values.nbytes
        for alias, target in ALOHA_LINKS.items():
            del f[alias]
            f[alias] = f[target]
    raw.unlink()
    return path


@pytest.mark.slow
def test_listing_1000_recordings_reads_no_array(store, rec, tmp_path, monkeypatch):
    template = _template_with_unreadable_arrays(tmp_path, rec)
    with h5py.File(template, "r") as f, pytest.raises(OSError):
        f["observations/qpos"][()]  # proof that touching an array fails
    with pytest.raises(RecordingError, match="keeps its data in external files"):
        probe = RecordingStore(tmp_path / "probe")
        shutil.copyfile(template, probe.path("probe"))
        probe.load("probe")
    for i in range(1000):
        shutil.copyfile(template, store.path(f"rec-{i:04d}"))

    # Second proof: any array read through h5py raises.
    def forbidden(*args, **kwargs):
        raise AssertionError("listing read an array")

    monkeypatch.setattr(h5py.Dataset, "__getitem__", forbidden)
    monkeypatch.setattr(h5py.Dataset, "read_direct", forbidden)
    monkeypatch.setattr(h5py.Dataset, "__array__", forbidden)
    infos = store.list()
    assert len(infos) == 1000
    assert all(info.error is None for info in infos)
    assert {info.n_samples for info in infos} == {rec.n_samples}
    assert infos[0].duration == pytest.approx(rec.n_samples / rec.rate)
    assert infos[0].meta.parent == rec.meta.parent and infos[0].units == ("leader", "follower", "editor")


def test_derived_names_of_a_long_name_stay_valid(store, rec):
    store.save(rec, "a" * 120)
    name = store.speed_up("a" * 120, 3)
    assert len(name) <= 120 and store.load(name).meta.parent == "a" * 120


def test_links_into_other_files_are_refused(store, rec, tmp_path):
    other = tmp_path / "other.h5"
    write_h5(other, rec)
    store.save(rec, "linked")
    with h5py.File(store.path("linked"), "a") as f:
        del f["units/leader"]
        f["units/leader"] = h5py.ExternalLink(str(other), "/units/leader")
    with pytest.raises(RecordingError, match="'/units/leader' is a ExternalLink; only hard links are read"):
        store.load("linked")


def test_listing_shows_a_bad_file_without_failing(store, rec):
    store.save(rec, "good")
    (store.root / "bad.h5").write_bytes(b"not hdf5 at all")
    infos = {info.name: info for info in store.list()}
    assert infos["good"].error is None
    assert infos["bad"].error.endswith("bad.h5: not an HDF5 file")
