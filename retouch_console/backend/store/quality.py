"""A recording's quality label: ``accepted``, ``rejected`` or none (unlabelled).

The label is the root attribute ``quality`` of the file (text); exports given
``--accepted-only`` keep the recordings labelled ``accepted``. A recording without the label is
accepted when its ``outcome`` is ``success`` and it is complete, the only verdict the console
writes itself today. Read from attributes only (no array).
"""

from __future__ import annotations

from retouch_console.backend.store.h5file import _attrs, _open
from retouch_console.backend.store.store import RecordingStore
from retouch_console.backend.store.validate import fail
from retouch_console.errors import RecordingError

#: The labels a recording may carry.
QUALITY_LABELS = ("accepted", "rejected")


def quality_label(store: RecordingStore, name: str) -> str | None:
    """The ``quality`` attribute of recording ``name``: "accepted", "rejected" or None."""
    path = store.path(name)
    with _open(path) as f:
        label = _attrs(f, str(path)).get("quality")
    if label is not None and label not in QUALITY_LABELS:
        raise fail(str(path), f"attribute 'quality' must be {' or '.join(QUALITY_LABELS)}, not {label!r}")
    return label


def is_accepted(store: RecordingStore, name: str) -> bool:
    """Labelled accepted; or, unlabelled, a complete take whose outcome is ``success``."""
    label = quality_label(store, name)
    if label is not None:
        return label == "accepted"
    info = store.info(name)
    if info.error is not None:
        raise RecordingError(info.error)
    return info.meta.outcome == "success" and not info.meta.incomplete
