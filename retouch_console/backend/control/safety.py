"""Controller-side safety: naming the input that was not finite.

Any NaN or inf in an input (a unit's angle, a recording's velocity or torque, a command) gives
zero torque on every driven unit and a fault reason that names the input found here; the torque
is clamped per joint to the configured limit by the tick (:func:`.laws.clamp`), so a torque
reference is always finite and within ±torque_limit.
"""

from __future__ import annotations

import numpy as np


def first_non_finite(named: dict[str, np.ndarray | None]) -> str | None:
    """The name of the first array that holds a NaN/inf (None arrays are skipped), else None."""
    for name, value in named.items():
        if value is not None and not np.isfinite(value).all():
            return name
    return None
