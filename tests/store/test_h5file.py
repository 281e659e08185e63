"""The HDF5 file: exact round trip, ALOHA/ACT compatibility, and every malformed kind refused."""

from __future__ import annotations

import h5py
import numpy as np
import pytest

from retouch_console.backend.store.h5file import FORMAT_VERSION, read_h5, read_header, write_h5
from retouch_console.errors import RecordingError


def test_exact_round_trip(tmp_path, rec, same_data):
    path = tmp_path / "r.h5"
    write_h5(path, rec)
    back = read_h5(path, "r")
    same_data(rec, back)
    assert back.meta == rec.meta.with_(name="r")


def test_round_trip_of_two_units_without_optional_metadata(tmp_path, rec, same_data):
    two = type(rec)(
        rec.time, rec.rate, rec.joint_names, {u: rec.units[u] for u in ("leader", "follower")}, rec.command,
        rec.meta.with_(alpha=None, parent=None, outcome=None, params={}),
    )  # fmt: skip
    write_h5(tmp_path / "two.h5", two)
    back = read_h5(tmp_path / "two.h5")
    same_data(two, back)
    assert back.meta == two.meta
    assert set(back.units) == {"leader", "follower"}


def test_a_plain_aloha_reader_reads_the_follower(tmp_path, rec):
    """What ACT's loader does: h5py, the episode keys and the 'sim' flag, nothing of ours."""
    path = tmp_path / "episode_0.hdf5"
    write_h5(path, rec)
    with h5py.File(path, "r") as root:
        is_sim = root.attrs["sim"]
        qpos = root["/observations/qpos"][()]
        qvel = root["/observations/qvel"][()]
        effort = root["/observations/effort"][()]
        action = root["/action"][()]
    assert not is_sim  # the fixture's backend is hardware
    follower = rec.units["follower"]
    np.testing.assert_array_equal(qpos, follower.angle)
    np.testing.assert_array_equal(qvel, follower.velocity)
    np.testing.assert_array_equal(effort, follower.reaction_torque)
    np.testing.assert_array_equal(action, rec.command.angle)
    assert qpos.shape == action.shape == (rec.n_samples, len(rec.joint_names))


def test_aloha_keys_are_links_not_copies(tmp_path, rec):
    path = tmp_path / "r.h5"
    write_h5(path, rec)
    with h5py.File(path, "r") as f:
        assert f["observations/qpos"].id == f["units/follower/angle"].id
        assert f["action"].id == f["command/angle"].id


def test_header_reads_metadata(tmp_path, rec):
    path = tmp_path / "r.h5"
    write_h5(path, rec)
    meta, rate, joints, units, n = read_header(path, "r")
    assert (rate, joints, n) == (rec.rate, rec.joint_names, rec.n_samples)
    assert units == ["leader", "follower", "editor"]
    assert meta == rec.meta.with_(name="r")


def _edit(path, edit):
    with h5py.File(path, "a") as f:
        edit(f)


def _replace(key, make):
    def edit(f):
        old = f[key][()]
        del f[key]
        f[key] = make(old)

    return edit


def _set_attr(key, value):
    """Set an attribute as this format stores it (text as fixed-length UTF-8)."""
    if isinstance(value, str):
        value = np.bytes_(value.encode())
    elif isinstance(value, list):
        value = np.array([v.encode() for v in value], dtype="S")

    def edit(f):
        f.attrs[key] = value

    return edit


def _set_attr_raw(key, value):
    """As h5py stores a Python value: a str becomes variable-length text."""

    def edit(f):
        f.attrs[key] = value

    return edit


def _delete(key):
    def edit(f):
        del f[key]

    return edit


def _nan_at(key, index, value):
    def edit(f):
        f[key][index] = value

    return edit


def _no_attr(key):
    def edit(f):
        del f.attrs[key]

    return edit


MALFORMED = {
    "missing qpos": (_delete("observations/qpos"), "missing dataset '/observations/qpos'"),
    "missing action": (_delete("action"), "missing dataset '/action'"),
    "missing command torque": (_delete("command/torque"), "missing dataset '/command/torque'"),
    "missing editor signal": (_delete("units/editor/torque_ref"), "dataset '/units/editor/torque_ref'"),
    "missing time": (_delete("time"), "missing dataset '/time'"),
    "missing rate": (_no_attr("rate"), "missing attribute 'rate'"),
    "missing version": (_no_attr("format_version"), "not a retouch-console recording"),
    "wrong joint count": (_replace("units/leader/angle", lambda a: a[:, :7]), "has 7 joints, expected 8"),
    "too few rows": (_replace("command/velocity", lambda a: a[:-1]), "has shape (199, 8), expected (200, 8)"),
    "time 2-D": (_replace("time", lambda t: np.stack([t, t], 1)), "'/time' has shape (200, 2), expected"),
    "text data": (_replace("command/angle", lambda a: a.astype("S8")), "has dtype |S8, expected float64"),
    "joint names vs data": (_set_attr("joint_names", ["a", "b"]), "has 8 joints, expected 2"),
    "nan": (_nan_at("units/editor/velocity", (17, 3), np.nan), "NaN or inf (first at tick 17, joint 4)"),
    "inf": (_nan_at("command/torque", (5, 0), -np.inf), "contains NaN or inf (first at tick 5, joint 1)"),
    "nan time": (_nan_at("time", 9, np.nan), "'time' contains NaN or inf (first at tick 9)"),
    "time repeats": (_nan_at("time", 10, 0.018), "time is not increasing (at tick 10"),
    "time backwards": (_nan_at("time", 150, 0.0), "time is not increasing (at tick 150"),
    "rate wrong": (_set_attr("rate", 250.0), "rate 250 Hz is inconsistent with the time vector"),
    "rate negative": (_set_attr("rate", -500.0), "rate -500.0 Hz must be positive"),
    "rate text": (_set_attr("rate", "fast"), "rate must be a number"),
    "newer version": (_set_attr("format_version", FORMAT_VERSION + 1), "is newer than this software reads"),
    "unknown unit": (_set_attr("units", ["follower", "ghost"]), "attribute 'units' must name the follower"),
    "bad operation": (_set_attr("operation", "stolen"), "operation 'stolen' is not one of"),
    "alpha out of range": (_set_attr("alpha", 1.5), "alpha 1.5 must be within [0, 1]"),
    "variable-length text": (
        _set_attr_raw("outcome", "success"),
        "attribute 'outcome' has an unsupported type",
    ),
    "2-D attribute": (_set_attr_raw("robot", np.zeros((2, 2))), "attribute 'robot' has an unsupported type"),
}


@pytest.mark.parametrize("kind", sorted(MALFORMED))
def test_malformed_file_is_refused_with_its_message(tmp_path, rec, kind):
    edit, message = MALFORMED[kind]
    path = tmp_path / "bad.h5"
    write_h5(path, rec)
    _edit(path, edit)
    with pytest.raises(RecordingError) as info:
        read_h5(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ")
    assert message in text
    assert "\n" not in text


def test_not_hdf5(tmp_path):
    path = tmp_path / "notes.h5"
    path.write_text("this is a text file\n")
    with pytest.raises(RecordingError, match=r"notes\.h5: not an HDF5 file$"):
        read_h5(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.h5"
    path.write_bytes(b"")
    with pytest.raises(RecordingError, match="empty file, not an HDF5 file"):
        read_h5(path)


@pytest.mark.parametrize("keep", [0.3, 0.9, 0.999])
def test_truncated(tmp_path, rec, keep):
    whole = tmp_path / "whole.h5"
    write_h5(whole, rec)
    data = whole.read_bytes()
    path = tmp_path / "cut.h5"
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(RecordingError, match=r"cut\.h5: truncated \(only \d+ bytes"):
        read_h5(path)


def test_missing_file(tmp_path):
    with pytest.raises(RecordingError, match="nothing.h5: file not found"):
        read_h5(tmp_path / "nothing.h5")


def test_aloha_key_that_disagrees_is_refused(tmp_path, rec):
    path = tmp_path / "r.h5"
    write_h5(path, rec)
    _edit(path, _replace("observations/qpos", lambda a: a + 1.0))
    with pytest.raises(RecordingError, match="'/observations/qpos' disagrees with '/units/follower/angle'"):
        read_h5(path)


def test_header_refuses_newer_version_without_reading_data(tmp_path, rec):
    path = tmp_path / "r.h5"
    write_h5(path, rec)
    _edit(path, _set_attr("format_version", 99))
    with pytest.raises(RecordingError, match="format version 99 is newer"):
        read_header(path)
