"""What every operator action of the console returns (widgets, panels and tests read it)."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Outcome:
    """The result of an action: ok, and the one-line message shown for it."""

    ok: bool
    message: str = ""
