"""The control core: the paper's observers, and its three controllers.

numpy and numba only: no I/O, no threads, no clocks, nothing from the rooms above. The model, the
observers, the laws and the clamp are written once, as kernels (:mod:`.jit`) that one tick
(:mod:`.tick`) runs for every driven unit and joint. See ``docs/control.md`` and the spec it
implements.
"""

from retouch_console.backend.control.bilateral import BilateralController
from retouch_console.backend.control.controller import Controller
from retouch_console.backend.control.motion_copying import MotionCopyingController
from retouch_console.backend.control.nominal import ChainGravity, NominalModel
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.retouch import RetouchController
from retouch_console.backend.control.types import CommandValues, ControlStep, TickResult, UnitResponse
from retouch_console.backend.control.unilateral import UnilateralController

__all__ = [
    "BilateralController",
    "ChainGravity",
    "CommandValues",
    "ControlParams",
    "ControlStep",
    "Controller",
    "MotionCopyingController",
    "NominalModel",
    "RetouchController",
    "TickResult",
    "UnilateralController",
    "UnitResponse",
]
