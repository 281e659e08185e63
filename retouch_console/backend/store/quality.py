"""Which recordings an export keeps with ``--accepted-only``.

The curator's label is the recording's ``quality`` (accepted / rejected / unlabelled, see
:mod:`.labels`). An unlabelled recording counts as accepted when it is a complete take whose
``outcome`` is ``success``, the only verdict the console writes by itself. Attributes only.
"""

from __future__ import annotations

from retouch_console.backend.store.store import RecordingStore
from retouch_console.errors import RecordingError


def is_accepted(store: RecordingStore, name: str) -> bool:
    """Labelled accepted; or, unlabelled, a complete take whose outcome is ``success``."""
    info = store.info(name)
    if info.error is not None:
        raise RecordingError(info.error)
    if info.meta.quality != "unlabelled":
        return info.meta.quality == "accepted"
    return info.meta.outcome == "success" and not info.meta.incomplete
