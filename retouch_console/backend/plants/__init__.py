"""Plants: every unit the controller drives or reads, behind one interface (:class:`Plant`)."""

from retouch_console.backend.control.types import UnitReading
from retouch_console.backend.plants.base import Plant, RigArm

__all__ = ["Plant", "RigArm", "UnitReading"]
