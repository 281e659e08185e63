"""The USB serial adapter's latency timer, read from sysfs, and how to fix it.

FTDI-based adapters (the U2D2) hold received bytes up to ``latency_timer`` ms before passing
them on (default 16 ms): every reply then costs that much and a 500 Hz loop is impossible. The
value lives in ``/sys/bus/usb-serial/devices/<ttyUSBn>/latency_timer``.
"""

from __future__ import annotations

import os
from pathlib import Path

SYSFS = Path("/sys/bus/usb-serial/devices")


def sysfs_path(port: str, root: Path = SYSFS) -> Path:
    """The latency_timer file of ``port`` (symlinks like /dev/serial/by-id/... resolved)."""
    return root / Path(os.path.realpath(port)).name / "latency_timer"


def read_latency_timer(port: str, root: Path = SYSFS) -> int | None:
    """The adapter's latency timer [ms], or None where the port has none (not a USB serial)."""
    try:
        return int(sysfs_path(port, root).read_text().strip())
    except (OSError, ValueError):
        return None


def udev_rule(latency_ms: int) -> str:
    """A udev rule that sets every FTDI adapter's latency timer to ``latency_ms`` at plug-in."""
    return f'ACTION=="add", SUBSYSTEM=="usb-serial", DRIVER=="ftdi_sio", ATTR{{latency_timer}}="{latency_ms}"'


def fix_message(port: str, found: int, wanted: int) -> str:
    """One line saying what is wrong and the two ways to fix it."""
    name = Path(os.path.realpath(port)).name
    return (
        f"{port}: USB latency timer is {found} ms, the 500 Hz loop needs {wanted} ms: run "
        f"'echo {wanted} | sudo tee {SYSFS / name / 'latency_timer'}' or install the udev rule "
        f"in docs/hardware.md ({udev_rule(wanted)}) and re-plug the adapter"
    )
