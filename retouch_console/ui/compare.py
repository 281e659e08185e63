"""Compare: a second recording beside the selected one, as a ghost, as traces and as a difference lane.

The second recording (by default the selected one's parent) is drawn as a third translucent arm
in its own colour (green), its command values are plotted beside the selected recording's, and
the *difference lane* under the plots shows, per joint and over the selected recording's time,
where the angle and the torque differ: |Δθ| [rad] and |Δτ| [N·m] as two heat strips.

The two are compared row by row on the selected recording's time. When one is the other's
child and the child stores ``/source_time`` (the parent time each of its rows came from:
speed-ups, re-timings, segment edits), that is the alignment; a child without it (a ReTouch or
a motion copy at speed k) is aligned by the ratio of the two speed factors (its row at t came
from the parent at t × k); two unrelated recordings are compared at equal times. Rows of the
selected recording that the other does not cover are left out (grey in the lane).
"""

from __future__ import annotations

import base64
import struct
import zlib
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import viser

from retouch_console.errors import RefusedError
from retouch_console.ui import checks, theme
from retouch_console.ui.text import as_html_text, as_markdown_text

#: The dropdown's entry for "no comparison".
NONE = "(none)"
#: Columns of the difference lane (time bins over the selected recording).
LANE_BINS = 160
#: Height of one joint's row in the lane [px].
ROW_PX = 9
#: Colour of lane cells the other recording does not cover.
NO_DATA_RGB = (228, 228, 232)
SIGNALS = (("angle", "|Δθ|", "rad"), ("torque", "|Δτ|", "N·m"))


@dataclass(frozen=True)
class Track:
    """What a comparison needs of one recording: its command values on its own clock.

    start: its first time stamp [s]; time (N,) [s] from 0; angle, torque (N, n) [rad, N·m];
    source_time (N,) [s] on the parent's clock (as stored) or None; the parent's name or None;
    speed_factor (× the lineage's first recording).
    """

    name: str
    start: float
    time: np.ndarray
    angle: np.ndarray
    torque: np.ndarray
    source_time: np.ndarray | None
    parent: str | None
    speed_factor: float

    @classmethod
    def of(cls, name: str, recording) -> Track:
        """The track of a loaded recording."""
        time = np.asarray(recording.time, dtype=float)
        source = recording.source_time
        return cls(
            name=name,
            start=float(time[0]),
            time=time - time[0],
            angle=np.asarray(recording.command.angle, dtype=float),
            torque=np.asarray(recording.command.torque, dtype=float),
            source_time=None if source is None else np.asarray(source, dtype=float),
            parent=recording.meta.parent,
            speed_factor=float(recording.meta.speed_factor),
        )

    @property
    def duration(self) -> float:
        return float(self.time[-1]) if len(self.time) else 0.0


def alignment(selected: Track, other: Track) -> tuple[np.ndarray, str]:
    """For each row of ``selected``, the time [s] of ``other`` it compares with (NaN: none), and
    how that was found (in words, for the page)."""
    t = selected.time
    if selected.parent == other.name:  # other is the parent
        if selected.source_time is not None:
            at, how = selected.source_time - other.start, "on this recording's source time"
        else:
            ratio = selected.speed_factor / other.speed_factor
            at, how = t * ratio, f"on time × {ratio:g} (speed factors)"
    elif other.parent == selected.name:  # other is the child
        if other.source_time is not None:
            source = other.source_time - selected.start
            at = np.interp(t, source, other.time)
            at[(t < source[0]) | (t > source[-1])] = np.nan
            how = "on the child's source time"
        else:
            ratio = other.speed_factor / selected.speed_factor
            at, how = t / ratio, f"on time ÷ {ratio:g} (speed factors)"
    else:
        at, how = t.copy(), "on time (not parent and child)"
    at[(at < 0.0) | (at > other.duration)] = np.nan
    return at, how


def sample(time: np.ndarray, values: np.ndarray, at: np.ndarray) -> np.ndarray:
    """``values`` (M, n) at ``time`` (M,) [s], linearly interpolated at ``at`` (N,); NaN rows where
    ``at`` is NaN or outside ``time``."""
    out = np.full((len(at), values.shape[1]), np.nan)
    inside = np.isfinite(at)
    inside[inside] = (at[inside] >= time[0]) & (at[inside] <= time[-1])
    if not inside.any():
        return out
    position = np.interp(at[inside], time, np.arange(len(time), dtype=float))
    low = np.floor(position).astype(int)
    high = np.minimum(low + 1, len(time) - 1)
    frac = (position - low)[:, None]
    out[inside] = values[low] * (1.0 - frac) + values[high] * frac
    return out


def binned_max(time: np.ndarray, values: np.ndarray, duration: float, bins: int) -> np.ndarray:
    """The largest of ``values`` (N, n) in each of ``bins`` equal time bins over [0, duration] [s]:
    (n, bins), NaN where a bin has no finite value."""
    n = values.shape[1]
    out = np.full((n, bins), np.nan)
    column = np.clip((np.asarray(time) / max(duration, 1e-9) * bins).astype(int), 0, bins - 1)
    finite = np.isfinite(values).all(axis=1)
    for b in np.unique(column[finite]):
        rows = finite & (column == b)
        out[:, b] = values[rows].max(axis=0)
    return out


def heat_rgb(matrix: np.ndarray, scale: float, rgb: tuple[int, int, int]) -> np.ndarray:
    """``matrix`` (rows, cols) ≥ 0 as colours (rows, cols, 3) uint8: white at 0, ``rgb`` at
    ``scale`` and above, NO_DATA_RGB where NaN."""
    level = np.clip(np.nan_to_num(matrix, nan=0.0) / max(scale, 1e-12), 0.0, 1.0)[..., None]
    white = np.array([255.0, 255.0, 255.0])
    image = white * (1.0 - level) + np.array(rgb, dtype=float) * level
    image[np.isnan(matrix)] = NO_DATA_RGB
    return np.round(image).astype(np.uint8)


def png_bytes(image: np.ndarray) -> bytes:
    """An (H, W, 3) uint8 image as PNG (8-bit RGB, no filter)."""
    height, width, _ = image.shape
    raw = b"".join(b"\x00" + image[y].tobytes() for y in range(height))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))

    header = struct.pack(">IIBBBBB", width, height, 8, 2, 0, 0, 0)
    body = chunk(b"IHDR", header) + chunk(b"IDAT", zlib.compress(raw, 6)) + chunk(b"IEND", b"")
    return b"\x89PNG\r\n\x1a\n" + body


@dataclass(frozen=True)
class Difference:
    """The two recordings' difference on the selected one's time: per signal ("angle", "torque")
    |Δ| (N, n); which other recording, and how the rows were aligned."""

    other: str
    how: str
    time: np.ndarray
    duration: float
    absolute: dict[str, np.ndarray]

    @classmethod
    def between(cls, selected: Track, other: Track, aligned: dict[str, np.ndarray], how: str) -> Difference:
        absolute = {s: np.abs(getattr(selected, s) - aligned[s]) for s, _, _ in SIGNALS}
        return cls(other.name, how, selected.time, selected.duration, absolute)

    def peak(self, signal: str) -> tuple[float, int, float] | None:
        """(largest |Δ|, its joint (0-based), its time [s]) of ``signal``, or None (no overlap)."""
        values = self.absolute[signal]
        if not np.isfinite(values).any():
            return None
        row, joint = np.unravel_index(np.nanargmax(values), values.shape)
        return float(values[row, joint]), int(joint), float(self.time[row])


def lane_html(diff: Difference, joint_labels: list[str], cursor: float | None, bins: int = LANE_BINS) -> str:
    """The difference lane as HTML: per signal a heat strip (a PNG, one row per joint), each
    row's peak at its right, one colour scale per signal (its full colour stated), the cursor."""
    covered = np.isfinite(diff.absolute["angle"]).all(axis=1).mean() if len(diff.time) else 0.0
    other = as_html_text(diff.other)  # a recording's name: text here, never markup
    parts = [
        f'<div data-compare="{other}" style="font:11px sans-serif;color:#333;padding:0 4px">'
        f"<div><b>Difference</b> from <b>{other}</b> {as_html_text(diff.how)} · {100 * covered:.0f} % of rows"
        " compared (grey: not covered)</div>"
    ]
    bins = max(1, min(bins, (len(diff.time) - 1) // 2))  # two rows or more in every bin
    left = "" if cursor is None else f"{100 * np.clip(cursor / max(diff.duration, 1e-9), 0, 1):.1f}%"
    for signal, label, unit in SIGNALS:
        per_bin = binned_max(diff.time, diff.absolute[signal], diff.duration, bins)
        peak = diff.peak(signal)
        scale = peak[0] if peak is not None and peak[0] > 0 else 1.0
        image = heat_rgb(per_bin, scale, theme.COMPARE_RGB)
        uri = "data:image/png;base64," + base64.b64encode(png_bytes(image)).decode("ascii")
        rows = np.nanmax(np.where(np.isfinite(diff.absolute[signal]), diff.absolute[signal], -np.inf), axis=0)
        names = "<br>".join(as_html_text(label) for label in joint_labels)
        peaks = "<br>".join("–" if not np.isfinite(v) else f"{v:.3g}" for v in rows)
        where = (
            "no overlap"
            if peak is None
            else f"full colour {scale:.3g} {unit} (J{peak[1] + 1} at {peak[2]:.2f} s)"
        )
        height = ROW_PX * len(joint_labels)
        line = (
            ""
            if not left
            else f'<div style="position:absolute;left:{left};top:0;bottom:0;width:2px;'
            f'background:{theme.hex_rgb(theme.CURSOR_RGB)}"></div>'
        )
        parts.append(
            f'<div style="margin-top:3px">{label} [{unit}] · {where}</div>'
            f'<div style="display:flex;font-size:8px;line-height:{ROW_PX}px">'
            f'<div style="width:24px">{names}</div>'
            f'<div style="position:relative;flex:1;height:{height}px">'
            f'<img data-lane="{signal}" src="{uri}" alt="{label} per joint over time" '
            f'style="width:100%;height:{height}px;image-rendering:pixelated;display:block">{line}</div>'
            f'<div style="width:42px;text-align:right">{peaks}</div></div>'
        )
    span = f"0 s … {diff.duration:.2f} s of the selected recording"
    parts.append(f'<div style="color:#868e96">{span}</div></div>')
    return "".join(parts)


class ComparePanel:
    """The *Compare* folder (which recording to compare with), the second ghost and the lane.

    scene: the console's :class:`~retouch_console.ui.scene.ConsoleScene` (the ghost is added to
    it); plots: the :class:`~retouch_console.ui.plots.PlotPanel` (its comparison traces); store:
    the recording store. :meth:`add_lane` puts the lane where the caller's container is.
    """

    GHOST = "compare"

    def __init__(
        self,
        gui: viser.GuiApi,
        scene,
        plots,
        store,
        joint_names: list[str],
        on_choose: Callable[[str, int | None], object],
    ) -> None:
        self.scene, self.plots, self.store = scene, plots, store
        self.joint_labels = [f"J{i + 1}" for i in range(len(joint_names))]
        self.selected: Track | None = None
        self.other: Track | None = None
        self.at: np.ndarray | None = None  # for each selected row, the other's time [s]
        self.difference: Difference | None = None
        self._cursor: float | None = None
        self._lane_key: tuple | None = None
        scene.add_ghost(self.GHOST, theme.COMPARE_RGB)
        scene.set_visible(self.GHOST, False)
        with gui.add_folder("Compare"):
            self.dropdown = gui.add_dropdown(
                "Compare with", (NONE,), hint="a second recording (green ghost, plots, difference lane)"
            )
            self.summary = gui.add_markdown("")
        self.lane = None
        self.names: list[str] = []

        def chosen(event: viser.GuiEvent) -> None:
            if event.client is not None:  # an operator's choice, not the console's own
                on_choose(self.dropdown.value, event.client_id)

        self.dropdown.on_update(chosen)

    def add_lane(self, gui: viser.GuiApi) -> None:
        """Add the difference lane in the current container (under the plots)."""
        self.lane = gui.add_html("")

    # ---------------------------------------------------------------- the console's calls
    def show_selected(self, name: str, recording, names: list[str]) -> str | None:
        """A recording was selected: offer every other one, and compare with its parent when
        it has one (returned; None: no comparison)."""
        self.selected = Track.of(name, recording)
        self.set_names(names)
        parent = recording.meta.parent
        default = parent if parent in names and parent != name else None
        try:
            self.choose(default, names)
        except RefusedError:  # the parent cannot be read: no comparison (its reason is shown)
            self.choose(None, names)
        return default

    def set_names(self, names: list[str]) -> None:
        """The recordings there are now (after a save, a rename, a delete): the choices."""
        self.names = list(names)
        selected = None if self.selected is None else self.selected.name
        self.dropdown.options = (NONE, *(n for n in names if n != selected))
        if self.other is not None and self.other.name not in names:
            self._clear()  # renamed or deleted: nothing to compare with any more
        elif self.other is not None:
            self.dropdown.value = self.other.name

    def choose(self, name: str | None, names: list[str]) -> None:
        """Compare with recording ``name`` (None or NONE: no comparison); a page's name must be
        one of ``names``. Raises RefusedError (nothing changes) when it cannot be loaded."""
        if name in (None, NONE):
            self._clear()
            return
        if self.selected is None:
            raise RefusedError("select a recording first")
        checks.choice(name, [n for n in names if n != self.selected.name], "comparison")
        self._set(Track.of(name, self.store.load(name)))  # unreadable: a RetouchError refuses it

    def _set(self, other: Track) -> None:
        selected = self.selected
        self.other = other
        self.at, how = alignment(selected, other)
        aligned = {s: sample(other.time, getattr(other, s), self.at) for s, _, _ in SIGNALS}
        self.difference = Difference.between(selected, other, aligned, how)
        self.plots.set_compare(aligned["angle"], aligned["torque"], label=other.name)
        self.dropdown.value = other.name
        self.scene.set_visible(self.GHOST, True)
        name, how = as_markdown_text(other.name), as_markdown_text(how)
        self.summary.content = f"green ghost: **{name}**, compared {how}"
        self._lane_key = None
        self._render_lane()

    def _clear(self) -> None:
        self.other = self.at = self.difference = None
        self.plots.set_compare(None, None)
        self.dropdown.value = NONE
        self.scene.set_visible(self.GHOST, False)
        self.summary.content = "*no comparison*"
        self._lane_key = None
        if self.lane is not None:
            self.lane.content = ""

    def pose(self, t: float) -> None:
        """Pose the ghost at the other recording's instant matching the selected one's ``t`` [s]."""
        if self.other is None or self.selected is None or self.at is None:
            return
        k = int(np.clip(np.searchsorted(self.selected.time, t), 0, len(self.at) - 1))
        at = self.at[k]
        if np.isfinite(at):
            row = int(np.clip(np.searchsorted(self.other.time, at), 0, len(self.other.time) - 1))
            self.scene.set_arm(self.GHOST, self.other.angle[row])

    def set_cursor(self, t: float | None) -> None:
        """Move the lane's cursor to ``t`` [s] (resent when it moved by a visible step)."""
        self._cursor = t
        self._render_lane()

    def _render_lane(self) -> None:
        if self.lane is None or self.difference is None:
            return
        shown = None if self._cursor is None else round(self._cursor / max(self.difference.duration, 1e-9), 3)
        key = (self.difference.other, shown)
        if key == self._lane_key:
            return
        self._lane_key = key
        self.lane.content = lane_html(self.difference, self.joint_labels, self._cursor)
