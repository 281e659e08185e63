"""CSV export and import: exact round trip, lab-style files, clear refusals."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from retouch_console.backend.store.csv_io import csv_columns, read_csv, write_csv
from retouch_console.errors import RecordingError


def test_round_trip_is_exact(tmp_path, rec, same_data):
    path = tmp_path / "take.csv"
    write_csv(rec, path)
    back = read_csv(path)
    same_data(rec, back)
    assert back.meta.operation == "imported" and back.meta.parent == "take.csv"


def test_header_names_every_column(tmp_path, rec):
    path = tmp_path / "take.csv"
    write_csv(rec, path)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert header == csv_columns(rec)
    assert header[0] == "time"
    assert header[1] == f"leader.angle.{rec.joint_names[0]}"
    assert f"editor.torque_ref.{rec.joint_names[-1]}" in header
    assert header[-1] == f"command.torque.{rec.joint_names[-1]}"
    assert len(rows) == rec.n_samples + 1
    assert len(header) == 1 + (3 * 4 + 3) * len(rec.joint_names)


def test_store_import_and_export(store, rec, tmp_path, same_data):
    store.save(rec, "take")
    out = store.export_csv("take", tmp_path / "out.csv")
    name = store.import_csv(out)
    assert name == "out"
    same_data(rec, store.load(name))


def _write(path, header, rows):
    with open(path, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(header)
        writer.writerows(rows)


def test_columns_in_any_order_and_command_from_the_leader(tmp_path):
    joints = ["j1", "j2"]
    signals = ["angle", "velocity", "reaction_torque", "torque_ref"]
    header = [f"{u}.{s}.{j}" for u in ("follower", "leader") for s in signals for j in joints][::-1] + [
        "time"
    ]
    n = 50
    table = np.random.default_rng(3).normal(size=(n, len(header)))
    table[:, -1] = np.arange(n) / 250.0
    _write(tmp_path / "lab.csv", header, table.tolist())
    rec = read_csv(tmp_path / "lab.csv", robot="crane_x7", backend="hardware")
    assert rec.rate == 250.0 and rec.joint_names == ("j2", "j1")  # order of first appearance
    column = header.index("leader.velocity.j1")
    np.testing.assert_array_equal(rec.units["leader"].velocity[:, 1], table[:, column])
    np.testing.assert_array_equal(rec.command.velocity, rec.units["leader"].velocity)
    np.testing.assert_array_equal(rec.command.torque, rec.units["leader"].reaction_torque)
    assert rec.meta.robot == "crane_x7" and rec.meta.backend == "hardware"


def _header(units=("leader", "follower")):
    return ["time"] + [
        f"{u}.{s}.j" for u in units for s in ("angle", "velocity", "reaction_torque", "torque_ref")
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("header", "rows", "message"),
    [
        (_header(), [], "has a header but no rows"),
        (_header() + ["follower.colour.j"], [[0.0] * 10], "unknown column 'follower.colour.j'"),
        (_header()[:-1], [[i / 500] + [0.0] * 7 for i in range(3)], "missing column 'follower.torque_ref.j'"),
        (
            _header(("follower",)),
            [[i / 500] + [0.0] * 4 for i in range(3)],
            "neither 'command.*' nor 'leader.*'",
        ),
        (_header(("leader",)), [[i / 500] + [0.0] * 4 for i in range(3)], "has no follower columns"),
        (_header()[1:], [[0.0] * 8 for _ in range(3)], "missing column 'time'"),
        (_header() + ["time"], [[0.0] * 10], "column 'time' appears twice"),
        (_header(), [[0.0] * 9, [0.002, "x"] + [0.0] * 7], "not a table of numbers"),
        (
            _header(),
            [[i / 500] + [0.0] * 8 for i in range(3)] + [[0.001] + [0.0] * 8],
            "time is not increasing",
        ),
        (_header(), [[i / 500] + [float("nan")] * 8 for i in range(3)], "contains NaN or inf"),
    ],
)
def test_malformed_csv_is_refused(tmp_path, header, rows, message):
    path = tmp_path / "bad.csv"
    _write(path, header, rows)
    with pytest.raises(RecordingError) as info:
        read_csv(path)
    assert str(info.value).startswith(f"{path}: ") and message in str(info.value)


def test_not_a_text_file(tmp_path):
    path = tmp_path / "binary.csv"
    path.write_bytes(b"\x89HDF\r\n\x1a\n\xff\xfe\x00")
    with pytest.raises(RecordingError):
        read_csv(path)
