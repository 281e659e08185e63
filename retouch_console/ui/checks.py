"""Checks of every value a page sends, on the server.

A page is not trusted: viser casts a widget's new value to the widget's type (so a slider's value
is a float, but may be NaN or 1e308; a dropdown's is any string) and lets a client change a
widget's other properties too (its min, max or options). So each check compares with the
console's own bounds, never with the widget's, and refuses with a one-line
:class:`~retouch_console.errors.RefusedError` naming the value.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from retouch_console.errors import RefusedError
from retouch_console.robot.config import RobotConfig

#: The speed factor's range in the console (its slider's): slower than recorded (k < 1) is as
#: valid as faster; Speed up saves ×k.
SPEED_RANGE = (0.25, 5.0)
#: ReTouch's internal-division ratio.
ALPHA_RANGE = (0.0, 1.0)
#: A hand target farther from the arm's base than this many times its reach is not a drag.
REACH_FACTOR = 2.0


def number(value: object, what: str, low: float, high: float) -> float:
    """``value`` as a float within [low, high], or a RefusedError naming ``what``."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise RefusedError(f"{what} must be a number, not {type(value).__name__}")
    number = float(value)
    if not math.isfinite(number):
        raise RefusedError(f"{what} {number!r} is not a finite number")
    if not low <= number <= high:
        raise RefusedError(f"{what} must lie between {low:g} and {high:g}, not {number:g}")
    return number


def choice(value: object, options: Sequence[str], what: str) -> str:
    """``value`` if it is one of ``options``, else a RefusedError (a name is shown shortened)."""
    if not isinstance(value, str) or value not in options:
        shown = repr(value)[:60]
        raise RefusedError(f"{what} {shown}: not one of the console's choices")
    return value


def reach(config: RobotConfig) -> float:
    """A bound on the hand's distance from the arm's base [m]: the chain's link lengths summed."""
    return float(sum(math.dist((0.0, 0.0, 0.0), joint.origin) for joint in config.joints))


def hand_pose(position: object, wxyz: object, max_distance: float) -> tuple[np.ndarray, np.ndarray]:
    """A drag target: position (3,) [m] within ``max_distance`` of the base, unit quaternion (4,)."""
    try:
        p = np.asarray(position, dtype=float).reshape(3)
        q = np.asarray(wxyz, dtype=float).reshape(4)
    except (TypeError, ValueError):
        raise RefusedError("hand pose: position must be 3 numbers and rotation 4") from None
    if not (np.all(np.isfinite(p)) and np.all(np.isfinite(q))):
        raise RefusedError("hand pose: not finite numbers")
    distance = float(np.linalg.norm(p))
    if distance > max_distance:
        raise RefusedError(f"hand pose {distance:.2f} m from the base: beyond reach ({max_distance:.2f} m)")
    norm = float(np.linalg.norm(q))
    if not norm > 1e-6:
        raise RefusedError("hand pose: the rotation is not a quaternion (zero norm)")
    return p, q / norm
