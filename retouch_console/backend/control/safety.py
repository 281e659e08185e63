"""Controller-side safety: a defined output for bad input, and the torque clamp.

Any NaN or inf in an input (a unit's angle, a recording's velocity or torque, a command) gives
zero torque on every driven unit and a fault reason; the torque is clamped per joint to the
configured limit, so a torque reference is always finite and within ±torque_limit.
"""

from __future__ import annotations

import numpy as np


def clamp(torque: np.ndarray, limit: np.ndarray) -> np.ndarray:
    """Clip ``torque`` [N·m] (…, n) to ±``limit`` (n,) [N·m], in place, and return it."""
    return np.clip(torque, -limit, limit, out=torque)


def first_non_finite(named: dict[str, np.ndarray | None]) -> str | None:
    """The name of the first array that holds a NaN/inf (None arrays are skipped), else None."""
    for name, value in named.items():
        if value is not None and not np.isfinite(value).all():
            return name
    return None
