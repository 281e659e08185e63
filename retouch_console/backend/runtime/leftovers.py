"""What a killed console leaves behind, and the next start's clean-up.

A runtime owns named system resources: its state board (shared memory), the semaphores of its
command queue, and the loop process's own blocks and semaphores. A polite stop releases them;
a console killed alone with -9 has them released by multiprocessing's resource tracker. But a
kill -9 of the whole process group (a service manager, ``kill -9 -PGID``) takes the tracker too,
and they stay in /dev/shm until reboot. So each runtime writes what it owns to a small ledger
file (one per runtime, in a per-user folder of the temporary directory) and removes it when it
stops; the next start releases whatever a ledger of a dead owner names. An owner is recognised
by its pid and its start time, so a reused pid is not mistaken for it.
"""

from __future__ import annotations

import json
import logging
import os
import signal
import tempfile
from dataclasses import asdict, dataclass, field
from multiprocessing import shared_memory
from pathlib import Path

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class Ledger:
    """The named resources one runtime owns: its owner, shared-memory blocks, semaphores, the
    pids of its processes (the loop, the recorder)."""

    owner: int
    owner_start: str
    blocks: tuple[str, ...] = ()
    semaphores: tuple[str, ...] = ()
    pids: tuple[int, ...] = field(default=())


def ledger_dir() -> Path:
    """The per-user folder of ledgers (the temporary directory is per-machine, as /dev/shm is)."""
    return Path(tempfile.gettempdir()) / f"retouch-console-{os.getuid()}"


def start_time(pid: int) -> str | None:
    """The start time of process ``pid`` (clock ticks since boot, /proc/PID/stat), None if gone."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            text = f.read()
    except OSError:
        return None
    return text.rsplit(")", 1)[1].split()[19]  # field 22; the name before ")" may hold spaces


def write_ledger(ledger: Ledger) -> Path:
    """Record what a runtime owns; returns the ledger's file (remove it with :func:`forget`)."""
    folder = ledger_dir()
    folder.mkdir(mode=0o700, exist_ok=True)
    path = folder / f"{ledger.owner}-{ledger.blocks[0] if ledger.blocks else 'runtime'}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(asdict(ledger)))
    os.replace(tmp, path)
    return path


def forget(path: Path | None) -> None:
    """The runtime released everything itself: its ledger goes."""
    if path is not None:
        try:
            path.unlink()
        except FileNotFoundError:
            pass


def release_dead() -> list[str]:
    """Release what every ledger of a dead owner names; returns one line per resource released."""
    released: list[str] = []
    folder = ledger_dir()
    if not folder.is_dir():
        return released
    for path in sorted(folder.glob("*.json")):
        try:
            raw = json.loads(path.read_text())
            ledger = Ledger(
                int(raw["owner"]),
                str(raw["owner_start"]),
                tuple(raw["blocks"]),
                tuple(raw["semaphores"]),
                tuple(int(p) for p in raw["pids"]),
            )
        except (OSError, ValueError, KeyError, TypeError):
            log.warning("ignoring an unreadable runtime ledger %s", path)
            continue
        if start_time(ledger.owner) == ledger.owner_start:
            continue  # its owner still runs
        released += release(ledger.pids, ledger.blocks, ledger.semaphores)
        forget(path)
    if released:
        log.warning("released what a killed console left: %s", ", ".join(released))
    return released


def release(pids, blocks, semaphores, *, tracked: bool = False) -> list[str]:
    """Kill the spawned processes, unlink the shared memory and semaphores named; idempotent.

    A name already gone was released by its owner and is left alone. ``tracked``: this process
    registered the semaphores with its resource tracker (a loop it started), so they are
    unregistered there too. Returns one line per resource released.
    """
    import _multiprocessing
    from multiprocessing import resource_tracker

    released: list[str] = []
    for pid in pids:
        if _is_spawned(pid):
            try:
                os.kill(pid, signal.SIGKILL)  # an orphaned recorder ignores SIGTERM
                released.append(f"process {pid}")
            except ProcessLookupError:
                pass
    for name in blocks:
        try:
            block = shared_memory.SharedMemory(name=name)
        except FileNotFoundError:
            continue
        block.close()
        block.unlink()
        released.append(f"shared memory {name}")
    for name in semaphores:
        try:
            _multiprocessing.sem_unlink(name)
        except FileNotFoundError:
            continue
        released.append(f"semaphore {name}")
        if tracked:
            resource_tracker.unregister(name, "semaphore")
    return released


def _is_spawned(pid: int) -> bool:
    """True when ``pid`` is alive and a ``multiprocessing`` child (not a reused pid)."""
    try:
        with open(f"/proc/{pid}/cmdline", "rb") as f:
            return b"multiprocessing" in f.read()
    except OSError:
        return False
