"""A curator's edits of the data folder: labels, names, the trash, the lineage.

The recorded data is never touched: a label (quality, notes, tags) changes attributes only, on a
copy of the file that then replaces it atomically (the file is at every moment either the old or
the new one, with the same arrays); a rename links the file under its new name before it drops
the old one and points the children's ``parent`` at the new name; deleting moves the file into
the data folder's ``.trash/`` sub-folder, from where :func:`restore` brings it back. Nothing a
click does is lost.
"""

from __future__ import annotations

import os
import shutil
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from retouch_console.backend.store.atomic import fsync_path, temporary_path
from retouch_console.backend.store.h5file import write_labels
from retouch_console.backend.store.info import RecordingInfo
from retouch_console.backend.store.paths import SUFFIX, check_name
from retouch_console.backend.store.recording import QUALITIES
from retouch_console.errors import RecordingError

#: Sub-folder of the data folder holding deleted recordings (listings skip it).
TRASH_DIR = ".trash"
#: Longest note [characters] and tag; at most this many tags (attributes stay small).
MAX_NOTES, MAX_TAG, MAX_TAGS = 2000, 40, 20


def check_labels(quality: str, notes: str, tags: Iterable[str]) -> tuple[str, str, tuple[str, ...]]:
    """Checked labels, or a one-line :class:`RecordingError`; tags are stripped, deduplicated."""
    if quality not in QUALITIES:
        raise RecordingError(f"quality must be one of {', '.join(QUALITIES)}, not {quality!r}")
    if not isinstance(notes, str) or len(notes) > MAX_NOTES:
        raise RecordingError(f"notes must be text of at most {MAX_NOTES} characters")
    clean: list[str] = []
    for tag in tags:
        tag = str(tag).strip()
        if not tag:
            continue
        if len(tag) > MAX_TAG or "," in tag:
            raise RecordingError(f"a tag is at most {MAX_TAG} characters without commas: {tag[:50]!r}")
        if tag not in clean:
            clean.append(tag)
    if len(clean) > MAX_TAGS:
        raise RecordingError(f"at most {MAX_TAGS} tags")
    return quality, notes, tuple(clean)


def parse_tags(text: str) -> tuple[str, ...]:
    """Tags from a comma-separated text ("grasp, slow" -> ("grasp", "slow"))."""
    return tuple(t.strip() for t in text.split(",") if t.strip())


def _rewrite_attributes(path: Path, edit) -> None:
    """Apply ``edit(attrs)`` to a copy of ``path`` and replace the file by it atomically."""
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    tmp = temporary_path(path.parent, path.stem)
    try:
        shutil.copyfile(path, tmp)
        with h5py.File(tmp, "r+") as f:
            edit(f.attrs)
        fsync_path(tmp)
        os.replace(tmp, path)
        fsync_path(path.parent)
    except OSError as exc:
        raise RecordingError(f"{path}: cannot rewrite its labels ({exc.strerror or exc})") from None
    finally:
        if tmp.exists():
            tmp.unlink()


def set_labels(path: Path, quality: str, notes: str, tags: Iterable[str]) -> None:
    """Write a recording's quality, notes and tags (its arrays stay byte for byte)."""
    quality, notes, clean = check_labels(quality, notes, tags)
    _rewrite_attributes(path, lambda attrs: write_labels(attrs, quality, notes, clean))


def set_parent(path: Path, parent: str) -> None:
    """Point a recording's ``parent`` attribute at ``parent`` (after the parent was renamed)."""
    _rewrite_attributes(path, lambda attrs: attrs.__setitem__("parent", np.bytes_(parent.encode())))


def rename(root: Path, old: str, new: str, children: Iterable[str]) -> None:
    """Rename recording ``old`` to ``new`` (refused if taken) and re-point ``children``."""
    old, new = check_name(old), check_name(new)
    source, target = root / f"{old}{SUFFIX}", root / f"{new}{SUFFIX}"
    if not source.is_file():
        raise RecordingError(f"no recording '{old}'")
    try:
        os.link(source, target)  # fails when the name is taken: nothing is replaced
    except FileExistsError:
        raise RecordingError(f"a recording '{new}' exists already; choose another name") from None
    except OSError as exc:
        raise RecordingError(f"cannot rename '{old}' ({exc.strerror})") from None
    source.unlink()
    fsync_path(root)
    for child in children:
        set_parent(root / f"{child}{SUFFIX}", new)


def trash(root: Path, name: str) -> str:
    """Move recording ``name`` into the trash; returns its name there (for :func:`restore`)."""
    name = check_name(name)
    source = root / f"{name}{SUFFIX}"
    if not source.is_file():
        raise RecordingError(f"no recording '{name}'")
    folder = root / TRASH_DIR
    folder.mkdir(exist_ok=True)
    stem, k = name, 1
    while (folder / f"{stem}{SUFFIX}").exists():  # the same name deleted twice: keep both
        k += 1
        stem = f"{name}.{k}"
    os.rename(source, folder / f"{stem}{SUFFIX}")
    fsync_path(folder)
    fsync_path(root)
    return stem


def restore(root: Path, trashed: str, name: str) -> None:
    """Bring ``trashed`` back from the trash as recording ``name`` (refused if that name is taken)."""
    source = root / TRASH_DIR / f"{trashed}{SUFFIX}"
    target = root / f"{check_name(name)}{SUFFIX}"
    if not source.is_file():
        raise RecordingError(f"'{trashed}' is not in the trash")
    try:
        os.link(source, target)
    except FileExistsError:
        raise RecordingError(f"a recording '{name}' exists again; rename it first") from None
    source.unlink()
    fsync_path(root)


def trashed(root: Path) -> list[str]:
    """Names of the recordings in the trash (sorted)."""
    folder = root / TRASH_DIR
    if not folder.is_dir():
        return []
    return sorted(p.name[: -len(SUFFIX)] for p in folder.iterdir() if p.name.endswith(SUFFIX))


@dataclass
class LineageNode:
    """A recording in the lineage tree: how it was made (operation) and what was made from it."""

    name: str
    operation: str
    children: list[LineageNode] = field(default_factory=list)


def lineage(infos: Iterable[RecordingInfo]) -> list[LineageNode]:
    """The forest of recordings by parent (metadata only); a parent not in the folder is a root."""
    nodes = {i.name: LineageNode(i.name, i.meta.operation) for i in infos if i.meta is not None}
    parents = {i.name: i.meta.parent for i in infos if i.meta is not None}
    roots = []
    for name, node in nodes.items():
        parent = parents[name]
        if parent in nodes and parent != name:
            nodes[parent].children.append(node)
        else:
            roots.append(node)
    return roots


def children_of(infos: Iterable[RecordingInfo], name: str) -> list[str]:
    """Names of the recordings whose parent is ``name``."""
    return [i.name for i in infos if i.meta is not None and i.meta.parent == name]
