"""The console's segment edit: a range on the timeline, the edit speed, the blend, and what Stop
does inside a segment (``docs/time-domain-editing.md``).

The widgets only hold the operator's choice; :meth:`SegmentPanel.command` turns it into the
runtime's ``SetSegment`` when ReTouch starts (the runtime checks it). The panel also shows the
edited parts of the selected recording (its ``/edited`` mask) and, for a re-timed one, its
profile: Play of a re-timed recording runs on that recording's own timeline.
"""

from __future__ import annotations

import numpy as np
import viser

from retouch_console.backend.edits.segment import DEFAULT_BLEND, MAX_EDIT_SPEED, MIN_EDIT_SPEED
from retouch_console.backend.runtime import SetSegment
from retouch_console.ui.text import as_markdown_text

#: What the page says Stop does during a segment edit (the engine's rules, segment_edit.py).
STOP_RULE = (
    "Stop inside the segment: α falls to 0 over the blend, the post-roll plays, and what was done "
    "is **spliced** into a new version. Stop before the segment starts, or Stop twice: the edit is "
    "**discarded** (nothing saved). A safe stop discards it too."
)


def edited_ranges(time: np.ndarray, edited: np.ndarray | None) -> list[tuple[float, float]]:
    """The runs of edited rows as (start, end) times [s] (empty without a mask)."""
    if edited is None or not np.any(edited):
        return []
    mask = np.asarray(edited, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(np.int8), [0]])))
    t = np.asarray(time, dtype=float) - float(time[0])
    return [(float(t[a]), float(t[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


class SegmentPanel:
    """The "Segment edit" folder of the main panel."""

    def __init__(self, gui: viser.GuiApi) -> None:
        self.gui = gui
        self.folder = gui.add_folder("Segment edit")
        with self.folder:
            self.enabled = gui.add_checkbox(
                "Edit a segment only", False, hint="ReTouch edits the range below and splices it back"
            )
            self.range = self._range_slider(1.0, None)
            self.edit_speed = gui.add_slider(
                "Edit speed ×",
                MIN_EDIT_SPEED,
                MAX_EDIT_SPEED,
                0.05,
                1.0,
                hint="the segment's replay speed relative to the recording (0.5 = twice as slowly)",
            )
            self.blend = gui.add_slider("Blend [s]", 0.0, 2.0, 0.05, DEFAULT_BLEND, hint="α's ramp time")
            self.lead_in = gui.add_checkbox(
                "Lead-in from the start", False, hint="play the recording from its start up to the segment"
            )
            self.edited = gui.add_markdown("")
            self.rule = gui.add_markdown(STOP_RULE)
        self.duration = 1.0

    def _range_slider(self, duration: float, marks, order: float | None = None):
        return self.gui.add_multi_slider(
            "Segment [s]",
            0.0,
            duration,
            0.01,
            (0.0, duration),
            min_range=0.02,
            marks=marks,
            order=order,
            hint="t0 .. t1 of the recording; [ ] mark its edited parts",
        )

    def show_recording(self, recording) -> None:
        """A recording was selected: "Edit a segment only" goes off, the range spans its own
        timeline, its edited parts marked on it (``[`` where one starts, ``]`` where it ends) and
        listed below."""
        duration = max(float(recording.duration), 0.02)
        # the range below is made anew for this recording: an edit left on would ReTouch a
        # segment nobody chose for it
        self.enabled.value = False
        parts = edited_ranges(recording.time, getattr(recording, "edited", None))
        marks = tuple(mark for a, b in parts for mark in ((round(a, 2), "["), (round(b, 2), "]"))) or None
        # the marks are fixed when a slider is made: a new recording gets a new slider in place
        order = self.range.order
        self.range.remove()
        with self.folder:
            self.range = self._range_slider(duration, marks, order)
        self.duration = duration
        lines = []
        if parts:
            shown = ", ".join(f"{a:.2f}–{b:.2f} s" for a, b in parts[:6]) + (" …" if len(parts) > 6 else "")
            lines.append(f"edited parts: {shown}")
        m = recording.meta
        if getattr(m, "segment", None) is not None:
            speed = "?" if m.edit_speed is None else f"{m.edit_speed:g}"
            lines.append(f"this version edited {m.segment[0]:g}–{m.segment[1]:g} s at ×{speed}")
        if getattr(m, "speed_profile", None):
            # the profile is the file's text: shown as text, never as markup
            profile = as_markdown_text(m.speed_profile)
            lines.append(f"re-timed by {profile}: its own timeline, {recording.duration:.2f} s")
        self.edited.content = "  \n".join(lines) if lines else "*no edited parts*"

    def command(self) -> SetSegment:
        """The ``SetSegment`` for the next ReTouch (``SetSegment(None)`` when disabled)."""
        if not self.enabled.value:
            return SetSegment(None)
        t0, t1 = (float(v) for v in self.range.value)
        return SetSegment(
            t0, t1, float(self.edit_speed.value), float(self.blend.value), lead_in=bool(self.lead_in.value)
        )
