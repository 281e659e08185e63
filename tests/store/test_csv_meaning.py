"""CSV that carries its meaning: floats stay floats, the sidecar brings the metadata back,
nothing is overwritten unless asked."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from retouch_console.backend.store.csv_io import read_csv, sidecar_path, write_csv
from retouch_console.cli import main
from retouch_console.errors import RecordingError

pd = pytest.importorskip("pandas")


def _with_zeros_and_alpha(rec):
    """A ReTouch-like take: a leader torque reference of exact zeros, round numbers, per-tick α."""
    leader = rec.units["leader"]
    leader = dataclasses.replace(leader, torque_ref=np.zeros_like(leader.torque_ref))
    units = {**rec.units, "leader": leader}
    alpha = np.where(np.arange(rec.n_samples) < 80, 0.5, 1.0)
    return dataclasses.replace(rec, units=units, alpha=alpha)


def test_pandas_reads_every_column_as_float(tmp_path, rec):
    rec = _with_zeros_and_alpha(rec)
    path = tmp_path / "take.csv"
    write_csv(rec, path)
    frame = pd.read_csv(path)
    assert list(frame.columns)[-1] == "alpha"
    assert all(dtype == np.float64 for dtype in frame.dtypes), frame.dtypes[frame.dtypes != np.float64]
    np.testing.assert_array_equal(frame["time"].to_numpy(), rec.time)  # exact, not just close
    np.testing.assert_array_equal(frame[f"leader.torque_ref.{rec.joint_names[0]}"].to_numpy(), 0.0)
    np.testing.assert_array_equal(frame["alpha"].to_numpy(), rec.alpha)


def test_sidecar_names_units_and_metadata(tmp_path, rec):
    path = tmp_path / "take.csv"
    side = write_csv(rec, path)
    assert side == sidecar_path(path) == tmp_path / "take.meta.json"
    data = json.loads(side.read_text())
    assert data["rate"] == 500.0 and data["joint_names"] == list(rec.joint_names)
    units = {c["name"]: c["unit"] for c in data["columns"]}
    joint = rec.joint_names[2]
    assert units["time"] == "s" and units[f"follower.angle.{joint}"] == "rad"
    assert units[f"editor.velocity.{joint}"] == "rad/s" and units[f"command.torque.{joint}"] == "N·m"
    meta = data["meta"]
    assert meta["robot"] == "crane_x7" and meta["operation"] == "retouched" and meta["alpha"] == 0.5
    assert meta["parent"] == "take-x3" and meta["speed_factor"] == 3.0 and meta["params"]["kp"] == 256.0


def test_import_keeps_the_metadata(store, rec, tmp_path, same_data):
    rec = _with_zeros_and_alpha(rec)
    store.save(rec, "take")
    out = store.export_csv("take", tmp_path / "out.csv")
    back = store.load(store.import_csv(out))
    same_data(rec, back)  # α per tick included
    m, o = back.meta, rec.meta
    assert (m.robot, m.backend, m.controller, m.alpha, m.speed_factor, m.outcome, m.incomplete) == (
        o.robot, o.backend, o.controller, o.alpha, o.speed_factor, o.outcome, o.incomplete,
    )  # fmt: skip
    assert m.params == {**o.params, "cutoff": [10.0, 15.0]}
    assert m.operation == "imported" and m.parent == "take"  # lineage: the recording exported
    # A value given on import wins over the sidecar's.
    assert read_csv(out, robot="other", rate=500.0).meta.robot == "other"


def _derived(rec):
    """A segment-ReTouch-like take: rows 50 … 59 edited, replayed at half speed, on a parent clock
    starting at 12 s."""
    rec = _with_zeros_and_alpha(rec)
    edited = (np.arange(rec.n_samples) >= 50) & (np.arange(rec.n_samples) < 60)
    source_time = 12.0 + np.concatenate([[0.0], np.cumsum(np.where(edited, 0.5, 1.0)[:-1] / rec.rate)])
    return dataclasses.replace(rec, edited=edited, source_time=source_time)


def test_edited_and_source_time_columns(store, rec, tmp_path, same_data):
    rec = _derived(rec)
    store.save(rec, "take")
    out = store.export_csv("take", tmp_path / "out.csv")
    frame = pd.read_csv(out)
    assert list(frame.columns)[-3:] == ["alpha", "source_time", "edited"]
    assert all(dtype == np.float64 for dtype in frame.dtypes)  # the mask too: 0.0 / 1.0
    np.testing.assert_array_equal(frame["edited"].to_numpy(), rec.edited.astype(float))
    np.testing.assert_array_equal(frame["source_time"].to_numpy(), rec.source_time)
    units = {c["name"]: c["unit"] for c in json.loads(sidecar_path(out).read_text())["columns"]}
    assert units["source_time"] == "s" and units["edited"] == "1"
    back = store.load(store.import_csv(out))
    same_data(rec, back)  # source_time and the mask included, bit for bit
    assert back.edited.dtype == np.bool_ and np.flatnonzero(back.edited).tolist() == list(range(50, 60))
    # Without them (an original) neither column is written.
    original = dataclasses.replace(rec, edited=None, source_time=None)
    write_csv(original, tmp_path / "original.csv")
    assert list(pd.read_csv(tmp_path / "original.csv").columns)[-1] == "alpha"


def test_edited_column_must_be_zero_or_one(tmp_path, rec):
    path = tmp_path / "take.csv"
    write_csv(_derived(rec), path).unlink()
    lines = path.read_text().splitlines()
    row = lines[3].split(",")
    row[-1] = "0.5"
    lines[3] = ",".join(row)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RecordingError, match=r"column 'edited' must be 0 or 1, not 0.5 \(line 4\)"):
        read_csv(path)


def test_without_sidecar_as_before(tmp_path, rec):
    path = tmp_path / "take.csv"
    write_csv(rec, path).unlink()  # a CSV from elsewhere has no sidecar
    back = read_csv(path)
    assert back.meta.robot == "unknown" and back.meta.parent == "take.csv" and back.rate == 500.0


def test_refuses_to_overwrite_unless_forced(tmp_path, rec):
    path = tmp_path / "take.csv"
    write_csv(rec, path)
    before = path.read_bytes()
    with pytest.raises(RecordingError, match="take.csv: already exists; nothing was overwritten"):
        write_csv(rec, path)
    path.unlink()
    with pytest.raises(RecordingError, match="take.meta.json: already exists"):
        write_csv(rec, path)  # the sidecar alone is also kept
    assert not path.exists()
    write_csv(rec, path, force=True)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["take.csv", "take.meta.json"]  # no temporaries


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda d: "{not json", "not JSON"),
        (lambda d: json.dumps({**d, "format": "x"}), "not a retouch-console CSV sidecar"),
        (lambda d: json.dumps({**d, "format_version": 9}), "format version 9"),
        (lambda d: json.dumps({**d, "rate": -1}), "bad metadata"),
        (lambda d: json.dumps({**d, "columns": d["columns"][1:]}), "lists other columns than the header"),
        (lambda d: json.dumps({**d, "meta": {**d["meta"], "alpha": 7.0}}), "alpha 7.0 must be within"),
    ],
)
def test_bad_sidecar_is_refused(tmp_path, rec, edit, message):
    path = tmp_path / "take.csv"
    side = write_csv(rec, path)
    side.write_text(edit(json.loads(side.read_text())))
    with pytest.raises(RecordingError, match=message):
        read_csv(path)


def test_command_line_force(store, rec, tmp_path, capsys):
    store.save(rec, "take")
    out = str(tmp_path / "x.csv")
    args = ["export-csv", "take", out, "--data-dir", str(store.root)]
    assert main(args) == 0
    assert "x.meta.json" in capsys.readouterr().out
    assert main(args) == 2
    assert "nothing was overwritten" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert main(["import-csv", out, "--name", "back", "--data-dir", str(store.root)]) == 0
    assert store.load("back").meta.controller == "retouch"
