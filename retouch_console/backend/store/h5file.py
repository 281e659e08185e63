"""One recording as one HDF5 file (layout: ``docs/recording-format.md``).

The follower's data sits under the ALOHA/ACT episode keys (``/observations/qpos``, ``qvel``,
``effort``, ``/action``) as hard links to the full bilateral data (``/units/<unit>/<signal>``,
``/command/<signal>``, ``/time``), so an imitation-learning loader and this software read the
same bytes. Metadata are attributes of the root; controller parameters are attributes of
``/params``. Every failure to read is a one-line :class:`RecordingError` naming the file.
"""

from __future__ import annotations

import math
import os
import stat
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from retouch_console.backend.store.files import kind_of
from retouch_console.backend.store.recording import (
    COMMAND_SIGNALS,
    LINEAGE_FIELDS,
    UNIT_SIGNALS,
    UNITS,
    CommandTrack,
    Recording,
    RecordingMeta,
    UnitTrack,
)
from retouch_console.backend.store.validate import check_rate, check_recording, fail
from retouch_console.errors import RecordingError

FORMAT_NAME = "retouch-console recording"
#: Bump when a change would make an older reader misread a file; older readers then refuse it.
FORMAT_VERSION = 1
#: The ALOHA/ACT episode keys and the datasets they link to.
ALOHA_LINKS = {
    "observations/qpos": "units/follower/angle",
    "observations/qvel": "units/follower/velocity",
    "observations/effort": "units/follower/reaction_torque",
    "action": "command/angle",
}
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
# Optional metadata that is simply absent from the file when None.
_OPTIONAL_META = ("alpha", "parent", "outcome", *LINEAGE_FIELDS, "lineage")
# Optional text and number lineage attributes, by kind.
_LINEAGE_TEXT = ("alpha_schedule", "speed_profile", "lineage", "policy")
_LINEAGE_NUMBERS = ("edit_speed", "blend", "pre_roll", "post_roll", "profile_border")


def write_h5(path: Path, rec: Recording) -> None:
    """Write ``rec`` to ``path`` (which must not exist). Contiguous float64, no compression:
    fastest to write and read, and readable by every HDF5 tool. The name is not stored: a
    recording's name is its file's stem."""
    with h5py.File(path, "w-") as f:
        meta = rec.meta
        f.attrs["format"] = _text(FORMAT_NAME)
        f.attrs["format_version"] = FORMAT_VERSION
        f.attrs["rate"] = float(rec.rate)
        f.attrs["joint_names"] = _text(list(rec.joint_names))
        f.attrs["units"] = _text([u for u in UNITS if u in rec.units])
        f.attrs["sim"] = meta.backend == "simulation"  # ALOHA's flag
        for key in ("robot", "backend", "controller", "operation", "created", "software_version"):
            f.attrs[key] = _text(str(getattr(meta, key)))
        f.attrs["speed_factor"] = float(meta.speed_factor)
        f.attrs["incomplete"] = bool(meta.incomplete)
        if meta.alpha is not None:
            f.attrs["alpha"] = float(meta.alpha)
        for key in ("parent", "outcome", *_LINEAGE_TEXT):
            if getattr(meta, key) is not None:
                f.attrs[key] = _text(str(getattr(meta, key)))
        for key in _LINEAGE_NUMBERS:
            if getattr(meta, key) is not None:
                f.attrs[key] = float(getattr(meta, key))
        if meta.segment is not None:
            f.attrs["segment"] = np.asarray(meta.segment, dtype=np.float64)
        write_labels(f.attrs, meta.quality, meta.notes, meta.tags)
        params = f.create_group("params")
        for key, value in meta.params.items():
            if value is not None:  # HDF5 has no null: an unset parameter is simply absent
                params.attrs[key] = _encode_param(path, key, value)
        for key, values in rec.arrays().items():
            dtype = np.uint8 if key == "edited" else np.float64  # the mask: 0/1 per row
            f.create_dataset(key, data=np.ascontiguousarray(values, dtype=dtype))
        for alias, target in ALOHA_LINKS.items():
            f[alias] = f[target]


def write_labels(attrs, quality: str, notes: str, tags: tuple[str, ...]) -> None:
    """The curator's labels as attributes: ``quality`` (always, text), ``notes`` and ``tags``
    (only when not empty; an empty value removes the attribute)."""
    attrs["quality"] = _text(quality)
    for key, value in (("notes", notes), ("tags", list(tags))):
        if value:
            attrs[key] = _text(value)
        elif key in attrs:
            del attrs[key]


def _text(value: str | list[str]) -> np.ndarray:
    """Fixed-length UTF-8 strings. Never variable-length: reading those follows pointers into a
    heap, and a damaged pointer can hang or crash the HDF5 library."""
    items = [value] if isinstance(value, str) else value
    encoded = [item.encode("utf-8") for item in items]
    array = np.array(encoded, dtype=f"S{max([1, *map(len, encoded)])}")
    return array[0] if isinstance(value, str) else array


def _encode_param(path: Path, key: str, value: Any) -> Any:
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value)
    if isinstance(value, str):
        return _text(value)
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise fail(str(path), f"parameter '{key}' must be a number, string or list of numbers") from None
    if array.ndim != 1:
        raise fail(str(path), f"parameter '{key}' must be a flat list of numbers")
    return array


def _decode(value: Any) -> Any:
    """An attribute as a plain Python value (str, float, int, bool or list of floats)."""
    if isinstance(value, bytes):
        return value.decode("utf-8", "replace")
    if isinstance(value, np.ndarray):
        return [_decode(v) for v in value.tolist()]
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, np.generic):
        return value.item()
    return value


def _open(path: Path) -> h5py.File:
    """Open for reading, telling 'missing', 'not HDF5' and 'truncated' apart."""
    where = str(path)
    try:
        # stat before open: opening a FIFO waits for a writer for ever, a device reads garbage
        mode = os.stat(path).st_mode
        if not stat.S_ISREG(mode):
            raise fail(where, f"{kind_of(mode)}, not a regular file")
        with open(path, "rb") as f:
            head = f.read(len(_HDF5_SIGNATURE))
    except FileNotFoundError:
        raise fail(where, "file not found") from None
    except OSError as exc:
        raise fail(where, f"cannot read ({exc.strerror})") from None
    if head != _HDF5_SIGNATURE:
        raise fail(where, "empty file, not an HDF5 file" if not head else "not an HDF5 file")
    try:
        return h5py.File(path, "r")
    except Exception as exc:  # h5py raises OSError and others for broken files
        if "truncated" in str(exc):
            raise fail(
                where, f"truncated (only {os.path.getsize(path)} bytes of the file are there)"
            ) from None
        raise fail(where, f"not a readable HDF5 file ({_first_line(exc)})") from None


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0] if text else ''}"[:200]


def _attrs(obj: h5py.HLObject, where: str) -> dict[str, Any]:
    """All attributes of a file or group at once, as plain values, read straight from their
    low-level ids (h5py's per-access overhead would dominate a listing)."""
    manager = obj.attrs
    out = {}
    for key in manager:
        attr = manager.get_id(key)
        dtype, shape = attr.dtype, attr.shape
        # Only the plain kinds this format writes; anything else is damage or a foreign file,
        # and reading it could follow a broken heap pointer.
        if shape is None or dtype.kind not in "biufS" or dtype.subdtype is not None or len(shape) > 1:
            raise fail(where, f"attribute '{key}' has an unsupported type ({dtype}, shape {shape})")
        if math.prod(shape) > 65536:
            raise fail(where, f"attribute '{key}' is implausibly large ({shape})")
        value = np.empty(shape, dtype=dtype)
        attr.read(value, mtype=h5py.h5t.py_create(dtype))
        out[key] = _decode(value[()] if value.ndim == 0 else value)
    return out


def _attr(
    attrs: dict[str, Any], where: str, key: str, kind: type | tuple[type, ...], default: Any = ...
) -> Any:
    if key not in attrs:
        if default is ...:
            raise fail(where, f"missing attribute '{key}'")
        return default
    value = attrs[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if float in kinds and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    if not isinstance(value, kinds) or (isinstance(value, bool) and bool not in kinds):
        raise fail(where, f"attribute '{key}' must be {'/'.join(k.__name__ for k in kinds)}")
    return value


def _check_version(attrs: dict[str, Any], where: str) -> None:
    if "format_version" not in attrs:
        raise fail(where, "not a retouch-console recording (missing attribute 'format_version')")
    version = attrs["format_version"]
    if isinstance(version, bool) or not isinstance(version, int) or version < 1:
        raise fail(where, f"attribute 'format_version' must be a positive integer, not {version!r}")
    if version > FORMAT_VERSION:
        raise fail(
            where,
            f"format version {version} is newer than this software reads ({FORMAT_VERSION}):"
            " upgrade retouch-console to open it",
        )


def _meta(f: h5py.File, attrs: dict[str, Any], where: str, name: str | None) -> RecordingMeta:
    params: dict[str, Any] = {}
    if "params" in f:
        group = f["params"]
        if not isinstance(group, h5py.Group):
            raise fail(where, "'params' must be a group")
        params = _attrs(group, where)
    alpha = _attr(attrs, where, "alpha", float, None)
    if alpha is not None and not math.isfinite(alpha):
        raise fail(where, "attribute 'alpha' must be finite")
    speed = _attr(attrs, where, "speed_factor", float)
    if not (math.isfinite(speed) and speed > 0):
        raise fail(where, f"attribute 'speed_factor' must be positive and finite, not {speed}")
    lineage: dict[str, Any] = {key: _attr(attrs, where, key, str, None) for key in _LINEAGE_TEXT}
    for key in _LINEAGE_NUMBERS:
        value = _attr(attrs, where, key, float, None)
        if value is not None and not math.isfinite(value):
            raise fail(where, f"attribute '{key}' must be finite")
        lineage[key] = value
    segment = _attr(attrs, where, "segment", list, None)
    if segment is not None:
        if len(segment) != 2 or not all(isinstance(v, float) and math.isfinite(v) for v in segment):
            raise fail(where, "attribute 'segment' must be two finite times [t0, t1]")
        lineage["segment"] = (segment[0], segment[1])
    return RecordingMeta(
        **lineage,
        robot=_attr(attrs, where, "robot", str),
        backend=_attr(attrs, where, "backend", str),
        controller=_attr(attrs, where, "controller", str),
        params=params,
        alpha=alpha,
        speed_factor=speed,
        parent=_attr(attrs, where, "parent", str, None),
        operation=_attr(attrs, where, "operation", str),
        created=_attr(attrs, where, "created", str),
        software_version=_attr(attrs, where, "software_version", str),
        outcome=_attr(attrs, where, "outcome", str, None),
        incomplete=_attr(attrs, where, "incomplete", bool),
        name=name,
        quality=_attr(attrs, where, "quality", str, "unlabelled"),
        notes=_attr(attrs, where, "notes", str, ""),
        tags=_tags(attrs, where),
    )


def _tags(attrs: dict[str, Any], where: str) -> tuple[str, ...]:
    tags = _attr(attrs, where, "tags", (list, str), [])
    return tuple([tags] if isinstance(tags, str) else tags)


def _joint_names(attrs: dict[str, Any], where: str) -> tuple[str, ...]:
    names = _attr(attrs, where, "joint_names", (list, str))
    names = [names] if isinstance(names, str) else names
    if not names or not all(isinstance(n, str) and n for n in names) or len(set(names)) != len(names):
        raise fail(where, "attribute 'joint_names' must list distinct non-empty names")
    return tuple(names)


def _units(attrs: dict[str, Any], where: str) -> list[str]:
    units = _attr(attrs, where, "units", (list, str))
    units = [units] if isinstance(units, str) else units
    if "follower" not in units or not set(units) <= set(UNITS) or len(set(units)) != len(units):
        raise fail(
            where, f"attribute 'units' must name the follower and only {', '.join(UNITS)}, not {units}"
        )
    return units


def _dataset(f: h5py.File, where: str, key: str, checked: set[str] | None = None) -> h5py.Dataset:
    """The dataset at ``key``, reached through hard links only: a soft or external link could
    lead into another file, outside the data folder. ``checked`` remembers verified groups."""
    parts = key.split("/")
    checked = set() if checked is None else checked
    try:
        for depth in range(1, len(parts) + 1):
            prefix = "/".join(parts[:depth])
            if prefix in checked:
                continue
            link = f.get(prefix, getlink=True)
            if link is None:
                raise fail(where, f"missing dataset '/{key}'")
            if not isinstance(link, h5py.HardLink):
                raise fail(where, f"'/{prefix}' is a {type(link).__name__}; only hard links are read")
            if depth < len(parts):
                checked.add(prefix)
        ds = f.get(key)
    except RecordingError:
        raise
    except Exception as exc:
        raise fail(where, f"cannot open '/{key}' ({_first_line(exc)})") from None
    if not isinstance(ds, h5py.Dataset):
        raise fail(where, f"'/{key}' must be a dataset")
    return ds


def _n_samples(f: h5py.File, where: str) -> int:
    shape = _dataset(f, where, "time").shape
    if shape is None or len(shape) != 1:
        raise fail(where, f"'/time' has shape {shape}, expected (N,)")
    return int(shape[0])


def read_header(
    path: Path, name: str | None = None
) -> tuple[RecordingMeta, float, tuple[str, ...], list[str], int]:
    """Metadata, rate [Hz], joint names, units and sample count, read from attributes and dataset
    shapes only: no array is read (listing stays cheap however long the recordings are)."""
    where = str(path)
    f = _open(path)
    try:
        with f:
            attrs = _attrs(f, where)
            _check_version(attrs, where)
            rate = check_rate(where, _attr(attrs, where, "rate", (float, int, str)))
            meta = _meta(f, attrs, where, name)
            return meta, rate, _joint_names(attrs, where), _units(attrs, where), _n_samples(f, where)
    except RecordingError:
        raise
    except Exception as exc:  # corrupt metadata deep in the file: still one line, still ours
        raise fail(where, f"unreadable ({_first_line(exc)})") from None


def read_h5(path: Path, name: str | None = None) -> Recording:
    """Read and validate a whole recording."""
    where = str(path)
    size = os.path.getsize(path) if os.path.exists(path) else 0
    f = _open(path)
    try:
        with f:
            attrs = _attrs(f, where)
            _check_version(attrs, where)
            rate = check_rate(where, _attr(attrs, where, "rate", (float, int, str)))
            joint_names = _joint_names(attrs, where)
            units = _units(attrs, where)
            meta = _meta(f, attrs, where, name)
            n = _n_samples(f, where)
            shape = (n, len(joint_names))
            # A corrupt header can claim any size: never allocate more than the file could hold.
            budget = 64 * size + (1 << 20)

            checked: set[str] = set()

            def read(key: str, expect: tuple[int, ...]) -> np.ndarray:
                ds = _dataset(f, where, key, checked)
                if ds.shape != expect:
                    if len(expect) == 2 and ds.shape is not None and len(ds.shape) == 2 and ds.shape[0] == n:
                        raise fail(where, f"'/{key}' has {ds.shape[1]} joints, expected {expect[1]}")
                    raise fail(where, f"'/{key}' has shape {ds.shape}, expected {expect}")
                if ds.dtype.kind not in "fiu":
                    raise fail(where, f"'/{key}' has dtype {ds.dtype}, expected float64")
                if math.prod(expect) * 8 > budget:
                    raise fail(where, f"'/{key}' claims more data than the file holds")
                if ds.id.get_create_plist().get_external_count():
                    raise fail(where, f"'/{key}' keeps its data in external files; refused")
                try:
                    return np.asarray(ds[()], dtype=np.float64)
                except Exception as exc:
                    raise fail(where, f"cannot read '/{key}' ({_first_line(exc)})") from None

            time = read("time", (n,))
            # optional (files written before α was recorded per tick have none)
            alpha = read("alpha", (n,)) if "alpha" in f else None
            # provenance of derived recordings (absent from originals and older files)
            source_time = read("source_time", (n,)) if "source_time" in f else None
            edited = read("edited", (n,)) if "edited" in f else None
            if edited is not None:
                if not np.isin(edited, (0.0, 1.0)).all():
                    raise fail(where, "'/edited' must hold only 0 and 1")
                edited = edited.astype(bool)
            tracks = {u: UnitTrack(**{s: read(f"units/{u}/{s}", shape) for s in UNIT_SIGNALS}) for u in units}
            command = CommandTrack(**{s: read(f"command/{s}", shape) for s in COMMAND_SIGNALS})
            for alias, target in ALOHA_LINKS.items():
                ds = _dataset(f, where, alias, checked)
                if ds.id != f[target].id and not np.array_equal(read(alias, shape), read(target, shape)):
                    raise fail(where, f"'/{alias}' disagrees with '/{target}'")
        rec = Recording(time, rate, joint_names, tracks, command, meta, alpha, source_time, edited)
        check_recording(rec, where)
        return rec
    except RecordingError:
        raise
    except Exception as exc:
        raise fail(where, f"unreadable ({_first_line(exc)})") from None
