"""CSV in and out, one row per tick, one column per signal and joint, a header naming them.

Columns: ``time`` [s], then ``<unit>.<signal>.<joint>`` for every unit present (leader,
follower, editor; signals angle [rad], velocity [rad/s], reaction_torque [N·m], torque_ref
[N·m]), then ``command.<signal>.<joint>`` (angle, velocity, torque). Numbers are written with 17
significant digits, so export then import gives back the same float64 values. On import the
columns may come in any order; ``command.*`` may be left out when a leader is present (a
bilateral take's command values are the leader's responses); the rate is inferred from the
time column unless given.
"""

from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np

from retouch_console.backend.store.recording import (
    COMMAND_SIGNALS,
    UNIT_SIGNALS,
    UNITS,
    CommandTrack,
    Recording,
    RecordingMeta,
    UnitTrack,
)
from retouch_console.backend.store.validate import check_rate, check_recording, fail


def csv_columns(rec: Recording) -> list[str]:
    """The header of :func:`write_csv` for this recording."""
    columns = ["time"]
    for unit in UNITS:
        if unit in rec.units:
            columns += [f"{unit}.{s}.{j}" for s in UNIT_SIGNALS for j in rec.joint_names]
    columns += [f"command.{s}.{j}" for s in COMMAND_SIGNALS for j in rec.joint_names]
    return columns


def write_csv(rec: Recording, path: Path) -> None:
    """Write ``rec`` as CSV to ``path`` (replaced if it exists: exports are the user's files)."""
    blocks = [rec.time[:, None]]
    for unit in UNITS:
        if unit in rec.units:
            blocks += list(rec.units[unit].signals().values())
    blocks += list(rec.command.signals().values())
    table = np.hstack(blocks)
    try:
        with open(path, "w", newline="") as f:
            f.write(",".join(csv_columns(rec)) + "\n")
            np.savetxt(f, table, delimiter=",", fmt="%.17g")
    except OSError as exc:
        raise fail(str(path), f"cannot write ({exc.strerror})") from None


def read_csv(
    path: Path,
    *,
    rate: float | None = None,
    robot: str = "unknown",
    backend: str = "unknown",
    controller: str = "unknown",
) -> Recording:
    """Import a CSV as a recording (operation "imported", parent = the CSV's file name)."""
    where = str(path)
    try:
        with open(path, newline="") as f:
            header = next(csv.reader(f), None)
            if header is None:
                raise fail(where, "empty file, expected a header line")
            columns = [c.strip() for c in header]
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # "no data": reported below
                table = np.loadtxt(f, delimiter=",", ndmin=2, dtype=np.float64)
    except FileNotFoundError:
        raise fail(where, "file not found") from None
    except UnicodeDecodeError:
        raise fail(where, "not a text CSV file") from None
    except OSError as exc:
        raise fail(where, f"cannot read ({exc.strerror})") from None
    except ValueError as exc:
        raise fail(where, f"not a table of numbers ({str(exc).splitlines()[0]})") from None
    if table.shape[0] == 0:
        raise fail(where, "has a header but no rows")
    if table.shape[1] != len(columns):
        raise fail(where, f"rows have {table.shape[1]} values but the header names {len(columns)} columns")
    index = _index_columns(where, columns)
    if "time" not in index:
        raise fail(where, "missing column 'time'")
    time = table[:, index.pop("time")]
    joints = _joint_order(where, columns)

    def block(group: str, signal: str) -> np.ndarray:
        picks = []
        for joint in joints:
            key = f"{group}.{signal}.{joint}"
            if key not in index:
                raise fail(where, f"missing column '{key}'")
            picks.append(index[key])
        return table[:, picks]

    groups = {c.split(".", 1)[0] for c in columns if c != "time"}
    units = {u: UnitTrack(**{s: block(u, s) for s in UNIT_SIGNALS}) for u in UNITS if u in groups}
    if "follower" not in units:
        raise fail(where, "has no follower columns ('follower.angle.<joint>' ...)")
    if "command" in groups:
        command = CommandTrack(**{s: block("command", s) for s in COMMAND_SIGNALS})
    elif "leader" in units:
        leader = units["leader"]
        command = CommandTrack(leader.angle.copy(), leader.velocity.copy(), leader.reaction_torque.copy())
    else:
        raise fail(where, "has neither 'command.*' nor 'leader.*' columns to take the command values from")
    rate = _infer_rate(where, time) if rate is None else check_rate(where, rate)
    meta = RecordingMeta(
        robot=robot, backend=backend, controller=controller, operation="imported", parent=path.name
    )
    rec = Recording(time, rate, joints, units, command, meta)
    check_recording(rec, where)
    return rec


def _index_columns(where: str, columns: list[str]) -> dict[str, int]:
    index: dict[str, int] = {}
    known_signals = {**{u: UNIT_SIGNALS for u in UNITS}, "command": COMMAND_SIGNALS}
    for i, column in enumerate(columns):
        if column in index:
            raise fail(where, f"column '{column}' appears twice")
        if column != "time":
            parts = column.split(".", 2)
            if (
                len(parts) != 3
                or parts[0] not in known_signals
                or parts[1] not in known_signals[parts[0]]
                or not parts[2]
            ):
                raise fail(
                    where,
                    f"unknown column '{column}'"
                    " (expected time, <unit>.<signal>.<joint> or command.<signal>.<joint>)",
                )
        index[column] = i
    return index


def _joint_order(where: str, columns: list[str]) -> tuple[str, ...]:
    joints: list[str] = []
    for column in columns:
        if column != "time":
            joint = column.split(".", 2)[2]
            if joint not in joints:
                joints.append(joint)
    if not joints:
        raise fail(where, "has no signal columns")
    return tuple(joints)


def _infer_rate(where: str, time: np.ndarray) -> float:
    """1 / median period [Hz], rounded to 6 significant digits (undoes the decimal time)."""
    if time.shape[0] < 2:
        raise fail(where, "one row only: give the rate explicitly")
    period = float(np.median(np.diff(time)))
    if not (math.isfinite(period) and period > 0):
        raise fail(where, "time is not increasing, cannot infer the rate")
    return float(f"{1.0 / period:.6g}")
