"""CSV in and out, one row per tick, one column per signal and joint, a header naming them.

Columns: ``time`` [s], then ``<unit>.<signal>.<joint>`` for every unit present (leader,
follower, editor; signals angle [rad], velocity [rad/s], reaction_torque [N·m], torque_ref
[N·m]), then ``command.<signal>.<joint>`` (angle, velocity, torque), then ``alpha`` when the
recording has a per-tick ReTouch ratio, then, for a recording derived by a segment ReTouch or a
re-timing, ``source_time`` [s] (the parent's time each row came from) and ``edited`` (1.0 where
an edit changed the row, 0.0 where it is the parent's own). Each number is the shortest text
that reads back as the same float64, always with a decimal point or exponent (``0.0``, never
``0``), so every column reads back as float (pandas too) and export then import gives back the
same values.

Beside ``NAME.csv`` goes the sidecar ``NAME.meta.json`` (:func:`sidecar_path`): each column's
unit, the rate, joints, units present and the recording's metadata (robot, origin, lineage, α,
parameters). Import reads it back when it is there. On import the columns may come in any
order; ``command.*`` may be left out when a leader is present (a bilateral take's command values
are the leader's responses); without a sidecar the rate is inferred from the time column unless
given.
"""

from __future__ import annotations

import csv
import json
import math
import os
import warnings
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from retouch_console.backend.store.atomic import temporary_path
from retouch_console.backend.store.files import regular_file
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
from retouch_console.errors import RecordingError

#: What the sidecar says it is, and its version (a newer one is refused).
SIDECAR_FORMAT = "retouch-console csv"
SIDECAR_VERSION = 1
#: The unit of each signal's columns.
SIGNAL_UNITS = {
    "angle": "rad",
    "velocity": "rad/s",
    "reaction_torque": "N·m",
    "torque_ref": "N·m",
    "torque": "N·m",
}
#: The columns that are one value per row, not per joint, in the order written.
ROW_COLUMNS = ("time", "alpha", "source_time", "edited")
#: Metadata fields the sidecar carries back into an imported recording.
_KEPT_META = ("robot", "backend", "controller", "params", "alpha", "speed_factor", "outcome", "incomplete")


def sidecar_path(csv_path: Path) -> Path:
    """``NAME.meta.json`` beside ``NAME.csv`` (the metadata of that CSV)."""
    return csv_path.with_name(f"{csv_path.stem}.meta.json")


def csv_columns(rec: Recording) -> list[str]:
    """The header of :func:`write_csv` for this recording."""
    columns = ["time"]
    for unit in UNITS:
        if unit in rec.units:
            columns += [f"{unit}.{s}.{j}" for s in UNIT_SIGNALS for j in rec.joint_names]
    columns += [f"command.{s}.{j}" for s in COMMAND_SIGNALS for j in rec.joint_names]
    columns += [name for name in ROW_COLUMNS[1:] if getattr(rec, name) is not None]
    return columns


def column_unit(column: str) -> str:
    """The unit of a column of :func:`csv_columns` ("1" for the ratio α and the edited mask)."""
    if column in ("time", "source_time"):
        return "s"
    if column in ("alpha", "edited"):
        return "1"
    return SIGNAL_UNITS[column.split(".", 2)[1]]


def sidecar(rec: Recording, csv_name: str) -> dict[str, Any]:
    """The sidecar's content for ``rec`` written as ``csv_name``."""
    meta = {k: v for k, v in asdict(rec.meta).items() if k != "name" and v is not None}
    return {
        "format": SIDECAR_FORMAT,
        "format_version": SIDECAR_VERSION,
        "csv": csv_name,
        "recording": rec.meta.name,
        "rate": float(rec.rate),
        "rate_unit": "Hz",
        "joint_names": list(rec.joint_names),
        "units": [u for u in UNITS if u in rec.units],
        "columns": [{"name": c, "unit": column_unit(c)} for c in csv_columns(rec)],
        "meta": meta,
    }


def write_csv(rec: Recording, path: Path, *, force: bool = False) -> Path:
    """Write ``rec`` as CSV to ``path`` and its sidecar beside it; returns the sidecar's path.
    An existing CSV or sidecar is refused unless ``force`` (then both are replaced). Each file is
    written under a temporary name first, so a failed export leaves no half file."""
    side = sidecar_path(path)
    if not force:
        for existing in (path, side):
            if existing.exists():
                raise fail(str(existing), "already exists; nothing was overwritten (--force replaces it)")
    blocks = [rec.time[:, None]]
    for unit in UNITS:
        if unit in rec.units:
            blocks += list(rec.units[unit].signals().values())
    blocks += list(rec.command.signals().values())
    for name in ROW_COLUMNS[1:]:
        values = getattr(rec, name)
        if values is not None:
            blocks.append(np.asarray(values, dtype=np.float64)[:, None])  # the mask as 0.0 / 1.0
    table = np.hstack(blocks)
    text = json.dumps(sidecar(rec, path.name), indent=2, ensure_ascii=False, default=_plain) + "\n"
    folder = path.parent if str(path.parent) else Path(".")
    written: list[Path] = []
    try:
        tmp_csv, tmp_side = temporary_path(folder, path.stem), temporary_path(folder, side.stem)
        written = [tmp_csv, tmp_side]
        with open(tmp_csv, "w", newline="") as f:
            f.write(",".join(csv_columns(rec)) + "\n")
            for start in range(0, table.shape[0], 4096):  # bounded memory for the text
                chunk = _rows_text(table[start : start + 4096])
                f.write(chunk)
        tmp_side.write_text(text, encoding="utf-8")
        for tmp, final in ((tmp_csv, path), (tmp_side, side)):
            if force:
                os.replace(tmp, final)
            else:
                os.link(tmp, final)  # fails if the name appeared meanwhile: never overwrite
    except FileExistsError as exc:
        raise fail(str(exc.filename2 or path), "already exists; nothing was overwritten") from None
    except OSError as exc:
        raise fail(str(path), f"cannot write ({exc.strerror})") from None
    finally:
        for tmp in written:
            tmp.unlink(missing_ok=True)
    return side


def _plain(value: Any) -> Any:
    """numpy values in the parameters as JSON's numbers and lists."""
    if isinstance(value, (np.ndarray, np.generic)):
        return value.tolist()
    raise TypeError(f"{type(value).__name__} is not JSON")


def _rows_text(rows: np.ndarray) -> str:
    """Rows as CSV lines. Each number is the shortest text that reads back as the same float64
    (Python's repr), which always has a decimal point or an exponent: ``0.0``, ``1e-05``."""
    return "".join(",".join(map(repr, row)) + "\n" for row in rows.tolist())


def read_csv(
    path: Path,
    *,
    rate: float | None = None,
    robot: str | None = None,
    backend: str | None = None,
    controller: str | None = None,
) -> Recording:
    """Import a CSV as a recording (operation "imported").

    With a sidecar (:func:`sidecar_path`) the recording gets back its rate, robot, backend,
    controller, parameters, α, speed factor, outcome and completeness, and its parent is the
    recording the CSV was exported from; without one, parent is the CSV's file name and the rest
    "unknown" (rate: inferred from the time column). A value given here wins over the sidecar's.
    """
    where = str(path)
    kept = read_sidecar(path)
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
    alpha = table[:, index.pop("alpha")] if "alpha" in index else None
    source_time = table[:, index.pop("source_time")] if "source_time" in index else None
    edited = _edited_mask(where, table[:, index.pop("edited")]) if "edited" in index else None
    joints = _joint_order(where, columns)
    if kept is not None and kept["columns"] != columns:
        raise fail(
            where,
            f"its sidecar {sidecar_path(path).name} lists other columns than the header"
            " (remove the sidecar to import without its metadata)",
        )

    def block(group: str, signal: str) -> np.ndarray:
        picks = []
        for joint in joints:
            key = f"{group}.{signal}.{joint}"
            if key not in index:
                raise fail(where, f"missing column '{key}'")
            picks.append(index[key])
        return table[:, picks]

    groups = {c.split(".", 1)[0] for c in columns if c not in ROW_COLUMNS}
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
    fields: dict[str, Any] = {"robot": "unknown", "backend": "unknown", "controller": "unknown"}
    if kept is not None:
        fields.update(kept["meta"])
        fields["parent"] = kept["recording"] or path.name
        rate = kept["rate"] if rate is None else rate
    given = {"robot": robot, "backend": backend, "controller": controller}
    fields.update({k: v for k, v in given.items() if v})
    rate = _infer_rate(where, time) if rate is None else check_rate(where, rate)
    meta = RecordingMeta(**{"parent": path.name, **fields, "operation": "imported"})
    rec = Recording(time, rate, joints, units, command, meta, alpha, source_time, edited)
    check_recording(rec, where)
    return rec


def _edited_mask(where: str, values: np.ndarray) -> np.ndarray:
    """The ``edited`` column as a boolean mask; anything but 0 and 1 is refused."""
    bad = np.flatnonzero((values != 0) & (values != 1))
    if bad.size:
        value, line = float(values[bad[0]]), bad[0] + 2  # the header is line 1
        raise fail(where, f"column 'edited' must be 0 or 1, not {value!r} (line {line})")
    return values == 1


def _index_columns(where: str, columns: list[str]) -> dict[str, int]:
    index: dict[str, int] = {}
    known_signals = {**{u: UNIT_SIGNALS for u in UNITS}, "command": COMMAND_SIGNALS}
    for i, column in enumerate(columns):
        if column in index:
            raise fail(where, f"column '{column}' appears twice")
        if column not in ROW_COLUMNS:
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
                    " (expected time, <unit>.<signal>.<joint>, command.<signal>.<joint>, alpha,"
                    " source_time or edited)",
                )
        index[column] = i
    return index


def _joint_order(where: str, columns: list[str]) -> tuple[str, ...]:
    joints: list[str] = []
    for column in columns:
        if column not in ROW_COLUMNS:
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


def read_sidecar(csv_path: Path) -> dict[str, Any] | None:
    """The checked sidecar of ``csv_path`` (None when there is none): its ``columns`` (names),
    ``rate`` [Hz], ``recording`` (the name exported, or None) and ``meta`` (the fields kept)."""
    side = sidecar_path(csv_path)
    where = str(side)
    if not os.path.exists(side):
        return None
    regular_file(side)  # stat first: a FIFO named like a sidecar would block the read for ever
    try:
        data = json.loads(side.read_text(encoding="utf-8"))
    except FileNotFoundError:
        return None
    except (OSError, UnicodeDecodeError) as exc:
        raise fail(where, f"cannot read ({getattr(exc, 'strerror', None) or exc})") from None
    except json.JSONDecodeError as exc:
        raise fail(where, f"not JSON ({exc.msg}, line {exc.lineno})") from None
    if not isinstance(data, dict) or data.get("format") != SIDECAR_FORMAT:
        raise fail(where, f"not a retouch-console CSV sidecar (no \"format\": \"{SIDECAR_FORMAT}\")")
    version = data.get("format_version")
    if not isinstance(version, int) or version < 1 or version > SIDECAR_VERSION:
        raise fail(where, f"format version {version!r} is not one this software reads ({SIDECAR_VERSION})")
    columns, meta = data.get("columns"), data.get("meta")
    if not isinstance(columns, list) or not all(isinstance(c, dict) and "name" in c for c in columns):
        raise fail(where, "'columns' must list {\"name\": …, \"unit\": …} entries")
    if not isinstance(meta, dict):
        raise fail(where, "'meta' must be an object")
    recording = data.get("recording")
    rate = data.get("rate")
    try:
        rate = check_rate(where, rate)
        kept = {k: meta[k] for k in _KEPT_META if k in meta}
        RecordingMeta(**kept)  # the types are checked when the recording is validated
    except (TypeError, RecordingError) as exc:
        raise fail(where, f"bad metadata ({exc})") from None
    if not isinstance(kept.get("params", {}), dict):
        raise fail(where, "'meta.params' must be an object")
    return {
        "columns": [str(c["name"]) for c in columns],
        "rate": rate,
        "recording": recording if isinstance(recording, str) and recording else None,
        "meta": kept,
    }
