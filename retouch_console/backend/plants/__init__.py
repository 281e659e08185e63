"""Plants: every unit the controller drives or reads, behind one interface (:class:`Plant`)."""

from retouch_console.backend.plants.base import Plant, UnitReading

__all__ = ["Plant", "UnitReading"]
