"""Plants: every unit the controller drives or reads, behind one interface (:class:`Plant`)."""

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.plants.base import Plant

__all__ = ["Plant", "UnitReading"]
