"""Files the program is given: each is looked at with ``stat`` before it is opened.

Opening a FIFO waits for a writer that may never come, and a device or a folder read as a file
gives garbage or hangs; so every file argument (an input to read, an output to replace) is
checked to be a regular file first, and refused in one line if it is anything else. Paths are
compared after ``realpath``, so neither a symbolic link nor ``..`` leads around a check.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from retouch_console.errors import RecordingError

_KINDS = (
    (stat.S_ISDIR, "a folder"),
    (stat.S_ISFIFO, "a FIFO (named pipe)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)


def kind_of(mode: int) -> str:
    """What a non-regular file is, in words ("a FIFO (named pipe)", "a folder", …)."""
    for test, words in _KINDS:
        if test(mode):
            return words
    return "not a regular file"


def regular_file(path: str | os.PathLike, what: str | None = None) -> os.stat_result:
    """``stat`` of ``path`` (links followed) if it is an existing regular file, else a one-line
    RecordingError that starts with ``what`` (default: the path). Never opens the file."""
    where = what or str(path)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise RecordingError(f"{where}: no such file") from None
    except OSError as exc:
        raise RecordingError(f"{where}: cannot read ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise RecordingError(f"{where}: {kind_of(st.st_mode)}, not a regular file")
    return st


def replaceable_file(path: str | os.PathLike, what: str | None = None) -> None:
    """Refuse an output ``path`` that exists as anything but a regular file (a FIFO would block
    the writer, a device would receive the data); a missing one is fine."""
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as exc:
        raise RecordingError(f"{what or path}: cannot check ({exc.strerror})") from None
    if not stat.S_ISREG(st.st_mode):
        raise RecordingError(f"{what or path}: {kind_of(st.st_mode)}, not a file that can be written")


def real(path: str | os.PathLike) -> Path:
    """``path`` with ``~``, every symbolic link and every ``..`` resolved (it need not exist)."""
    return Path(os.path.realpath(Path(path).expanduser()))


def is_within(path: str | os.PathLike, folder: str | os.PathLike) -> bool:
    """True when ``path`` is ``folder`` or lies anywhere inside it, once both are resolved."""
    inner, outer = real(path), real(folder)
    return inner == outer or outer in inner.parents


def refuse_inside(path: str | os.PathLike, root: str | os.PathLike, what: str) -> None:
    """Refuse an output ``path`` that resolves to the data folder ``root`` or anything inside it:
    recordings, journals, ``.takes``, the trash are the store's, never a command's output,
    whatever ``--force`` says (links and ``..`` are resolved first). The folder need not exist."""
    if is_within(path, root):
        raise RecordingError(
            f"{what} {path}: lies in the data folder {real(root)}, whose files are the"
            " store's; write it elsewhere"
        )
