"""Where recordings live, and which names are allowed.

The data folder is, in order: the ``--data-dir`` flag, the ``RETOUCH_DATA_DIR`` environment
variable, else ``$XDG_DATA_HOME/retouch-console/recordings`` (``~/.local/share/...`` when
``XDG_DATA_HOME`` is unset). A recording named ``NAME`` is the file ``NAME.h5`` directly in that
folder; a name is letters, digits, ``.``, ``_`` and ``-``, so it can never reach outside. A name
given with the file's ``.h5`` is taken without it (``take.h5`` is the recording ``take``), so a
name itself never ends in ``.h5``: a file ``x.h5.h5`` or ``my take (copy).h5`` put into the folder
by hand is listed as unreadable, "not a valid recording name", and is never read.
"""

from __future__ import annotations

import argparse
import os
import re
from pathlib import Path

from retouch_console.errors import RecordingError

DATA_DIR_ENV = "RETOUCH_DATA_DIR"
SUFFIX = ".h5"
#: How the name of a take's camera file ends (``store/camera_file.py``; the camera process names
#: them ``cameras-<pid>-<random>-<take>`` + this, beside the takes' journals).
CAMERA_SUFFIX = ".cameras.h5"
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]{0,119}")


def default_data_dir() -> Path:
    """The data folder when neither flag nor environment variable is given."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "retouch-console" / "recordings"


def resolve_data_dir(flag: str | os.PathLike | None = None) -> Path:
    """The data folder: the flag, else ``RETOUCH_DATA_DIR``, else :func:`default_data_dir`."""
    if flag:
        return Path(flag).expanduser()
    env = os.environ.get(DATA_DIR_ENV)
    return Path(env).expanduser() if env else default_data_dir()


def add_data_dir_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--data-dir`` option, the same on every command that opens the store."""
    parser.add_argument(
        "--data-dir",
        default=None,
        metavar="DIR",
        help=f"folder of recordings (default: ${DATA_DIR_ENV}, else {default_data_dir()})",
    )


def check_name(name: str) -> str:
    """A valid recording name (a trailing ``.h5`` is dropped), or a one-line RecordingError."""
    if not isinstance(name, str):
        raise RecordingError(f"recording name must be a string, not {type(name).__name__}")
    stem = name[: -len(SUFFIX)] if name.endswith(SUFFIX) else name
    if not _NAME.fullmatch(stem) or ".." in stem or stem.endswith(SUFFIX):
        raise RecordingError(
            f"'{name}': not a valid recording name (use letters, digits, '.', '_' and '-',"
            " at most 120, starting with a letter or digit)"
        )
    return stem


def is_recording_name(stem: str) -> bool:
    """True when ``stem`` (a file's name without ``.h5``) is a name the store gives a recording."""
    try:
        return check_name(stem) == stem
    except RecordingError:
        return False


def recording_path(root: Path, name: str) -> Path:
    """The file of recording ``name`` in ``root``, checked to resolve inside ``root``."""
    path = root / (check_name(name) + SUFFIX)
    # A checked name has no separator, so only a symbolic link can lead elsewhere.
    if path.is_symlink() and path.resolve().parent != root.resolve():
        raise RecordingError(f"'{name}': resolves outside the data folder {root.resolve()}")
    return path
