"""The control core: the paper's observers, its three controllers, and recording transforms.

Pure numpy: no I/O, no threads, no clocks. Every block steps one tick of period T for all
joints at once. See ``docs/control.md`` and the spec it implements.
"""

from retouch_console.backend.control.nominal import ChainGravity, NominalModel
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.types import CommandValues, TickResult, UnitResponse

__all__ = [
    "ChainGravity",
    "CommandValues",
    "ControlParams",
    "NominalModel",
    "TickResult",
    "UnitResponse",
]
