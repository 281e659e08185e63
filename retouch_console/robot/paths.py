"""Where the robot folders are, from a checkout or from an installed package.

A checkout keeps them at ``<repo>/robots/``; the wheel ships the same folder inside the package
as ``retouch_console/robots/``. ``RETOUCH_ROBOTS_DIR`` overrides both (a user's own arm).

Plant profiles a user makes (``identify``) are the user's files, never written into the shipped
folder: they live in ``$XDG_DATA_HOME/retouch-console/profiles/<robot>/`` (``~/.local/share/...``
when ``XDG_DATA_HOME`` is unset), beside the recordings.
"""

from __future__ import annotations

import os
from pathlib import Path

from retouch_console.errors import ConfigError

_PACKAGE_DIR = Path(__file__).resolve().parent.parent


def robots_root() -> Path:
    """The folder that holds one sub-folder per robot."""
    override = os.environ.get("RETOUCH_ROBOTS_DIR")
    candidates = [Path(override)] if override else []
    candidates += [_PACKAGE_DIR / "robots", _PACKAGE_DIR.parent / "robots"]
    for candidate in candidates:
        if candidate.is_dir():
            return candidate
    raise ConfigError(f"{candidates[0]}: no robots folder found (set RETOUCH_ROBOTS_DIR)")


def robot_dir(name: str = "crane_x7") -> Path:
    """The folder of one robot: its ``robot.toml``, URDF and ``profiles/``."""
    path = robots_root() / name
    if not path.is_dir():
        raise ConfigError(f"{path}: robot folder not found")
    return path


def user_profiles_dir(robot: str) -> Path:
    """The folder of the plant profiles the user identified for ``robot`` (may not exist yet)."""
    base = os.environ.get("XDG_DATA_HOME") or os.path.join(os.path.expanduser("~"), ".local", "share")
    return Path(base) / "retouch-console" / "profiles" / robot
