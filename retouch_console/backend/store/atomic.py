"""Atomic, never-overwriting file creation: write a hidden temporary file, fsync it, then link it
under its final name (``link`` fails if the name exists, so nothing is ever replaced), and fsync
the folder so the new name survives a power cut."""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path

from retouch_console.errors import RecordingError


def fsync_path(path: Path) -> None:
    """Flush a file's (or a folder's) data and metadata to the disk."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def temporary_path(folder: Path, stem: str) -> Path:
    """A hidden, unique name in ``folder`` (listings skip names starting with '.')."""
    return folder / f".{stem}.{os.getpid()}.{secrets.token_hex(4)}.tmp"


def publish(tmp: Path, candidates: Iterator[Path], taken: str) -> Path:
    """Give the finished file ``tmp`` the first free name of ``candidates``; remove ``tmp``.

    Raises RecordingError(``taken``) when every candidate exists.
    """
    try:
        for final in candidates:
            try:
                os.link(tmp, final)
            except FileExistsError:
                continue
            except OSError:
                # A filesystem without hard links: rename is atomic too, but the existence check
                # before it is not, so this path is only a fallback.
                if final.exists():
                    continue
                os.rename(tmp, final)
            fsync_path(final.parent)
            return final
        raise RecordingError(taken)
    finally:
        tmp.unlink(missing_ok=True)


def write_new(
    folder: Path, stem: str, candidates: Iterator[Path], write: Callable[[Path], None], taken: str
) -> Path:
    """Run ``write(tmp)``, fsync, and publish under the first free candidate. On any failure the
    temporary file is removed and no final name appears."""
    tmp = temporary_path(folder, stem)
    try:
        write(tmp)
        fsync_path(tmp)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return publish(tmp, candidates, taken)
