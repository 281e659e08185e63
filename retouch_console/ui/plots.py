"""Plots (uPlot): angle and reaction torque of one chosen joint, recorded and live, with a cursor.

Each data update resends the arrays, so the plots are sent as decimated windows (at most
``max_points`` samples of the recording) and only when something changed. The time cursor is
a series of its own: two samples at the cursor time, at the bottom and the top of the data,
drawn as a vertical line (the other series are interpolated there so their lines stay whole).
Samples a series does not have (live data ahead of now) are NaN, which the canvas leaves
undrawn; uPlot's own autoscale would turn NaN into a NaN range, so the y range is computed here
(rounded outward, resent only when it changes).

The y range follows what a chart shows (:class:`FollowedRange`): the recording's traces and the
live ones together, with headroom. It widens at the next send once a trace would leave it (the
plots' rate, 5 Hz) and narrows only when what it shows would fill less than half of it, at most
every :data:`NARROW_AFTER_S` seconds, so the axis does not jitter: every change of the scales
rebuilds the chart in the page.
"""

from __future__ import annotations

import math
import threading
import time
from dataclasses import dataclass, field

import numpy as np
import viser
import viser.uplot

from retouch_console.ui import theme

MAX_POINTS = 400
#: Height of each chart [px].
PLOT_HEIGHT = 165


def stride_indices(n: int, max_points: int) -> np.ndarray:
    """Indices of at most ``max_points`` evenly strided samples of ``n``, first and last kept."""
    if n <= max_points:
        return np.arange(n)
    return np.unique(np.linspace(0, n - 1, max_points).round().astype(int))


def on_grid(grid: np.ndarray, time: np.ndarray, values: np.ndarray) -> np.ndarray:
    """``values`` (M,) at ``time`` (M,) [s] interpolated onto ``grid`` [s]; NaN outside its span."""
    out = np.full(grid.shape, np.nan)
    if len(time) == 0:
        return out
    inside = (grid >= time[0]) & (grid <= time[-1])
    out[inside] = np.interp(grid[inside], time, values)
    return out


def y_range(series: list[np.ndarray], margin: float = 0.08) -> tuple[float, float]:
    """A y range covering the finite values of ``series`` with ``margin`` × their span each side,
    rounded outward."""
    finite = np.concatenate([s[np.isfinite(s)] for s in series] + [np.zeros(0)])
    if finite.size == 0:
        return (-1.0, 1.0)
    low, high = float(finite.min()), float(finite.max())
    span = max(high - low, 1e-3)
    step = 10.0 ** np.floor(np.log10(span)) / 2.0
    low, high = low - margin * span, high + margin * span
    return (float(np.floor(low / step) * step), float(np.ceil(high / step) * step))


#: The y range of a chart with nothing to show yet (not kept: the first data replaces it).
EMPTY_RANGE = (-1.0, 1.0)
#: Headroom of a fresh or widened y range beyond what it shows, in spans of the data each side:
#: room for a live trace to grow before the chart is rebuilt again.
HEADROOM = 0.3
#: A trace nearer the axis's end than this share of the data's span widens the range.
EDGE = 0.02
#: Narrowest y range [rad or N·m]: a joint at rest does not magnify its encoder's ticks.
MIN_SPAN = 0.1
#: The range narrows only when what it shows, with headroom, would fill less than this share ...
NARROW_FILL = 0.5
#: ... and no sooner than this many seconds [s] after its last change.
NARROW_AFTER_S = 2.0


@dataclass
class FollowedRange:
    """One chart's y range, following what the chart shows (see the module's text).

    ``shown`` is the range in force, None before the chart had data; ``changed_at`` [s, a
    monotonic clock] when it last changed.
    """

    shown: tuple[float, float] | None = None
    changed_at: float = -math.inf

    def fit(self, series: list[np.ndarray]) -> tuple[float, float]:
        """What ``series`` need: :func:`y_range` with :data:`HEADROOM`, at least :data:`MIN_SPAN`."""
        low, high = y_range(series, margin=HEADROOM)
        pad = max(MIN_SPAN - (high - low), 0.0) / 2.0
        return (low - pad, high + pad)

    def follow(self, series: list[np.ndarray], now: float) -> tuple[float, float]:
        """The range for ``series`` (what the chart shows now) at time ``now`` [s]."""
        finite = np.concatenate([s[np.isfinite(s)] for s in series] + [np.zeros(0)])
        if finite.size == 0:
            return self.shown or EMPTY_RANGE
        fit = self.fit(series)
        if self.shown is None:
            return self._set(fit, now)
        low, high = self.shown
        lo, hi = float(finite.min()), float(finite.max())
        edge = EDGE * max(hi - lo, MIN_SPAN)
        if lo - edge < low or hi + edge > high:  # a trace would leave the axis: widen now
            return self._set((min(low, fit[0]), max(high, fit[1])), now)
        if now - self.changed_at >= NARROW_AFTER_S and fit[1] - fit[0] < NARROW_FILL * (high - low):
            return self._set(fit, now)
        return self.shown

    def _set(self, shown: tuple[float, float], now: float) -> tuple[float, float]:
        self.shown, self.changed_at = shown, now
        return shown


def x_range(x: np.ndarray) -> tuple[float, float]:
    """The time span [s] of ``x``, its end rounded up to a whole second (so a growing live trace
    changes it once a second, not every update), never empty."""
    low, high = float(np.min(x)), float(np.ceil(np.max(x) - 1e-9))
    return (low, high) if high - low > 1e-6 else (low, low + 1.0)


def with_cursor(grid: np.ndarray, series: list[np.ndarray], cursor: float | None) -> tuple[np.ndarray, ...]:
    """uPlot arrays ``(x, *series, cursor_series)``: the cursor inserted as a vertical segment.

    ``series`` are on ``grid``; the cursor series is NaN except at two samples at ``cursor``
    [s], spanning :func:`y_range` of all series.
    """
    if cursor is None or len(grid) == 0:
        return (grid, *series, np.full(grid.shape, np.nan))
    low, high = y_range(series)
    at = int(np.searchsorted(grid, cursor))
    x = np.insert(grid, [at, at], [cursor, cursor])
    out = [x]
    for s in series:
        finite_s = np.isfinite(s)
        value = np.interp(cursor, grid[finite_s], s[finite_s]) if finite_s.any() else np.nan
        if finite_s.any() and not grid[finite_s][0] <= cursor <= grid[finite_s][-1]:
            value = np.nan
        out.append(np.insert(s, [at, at], [value, value]))
    line = np.full(x.shape, np.nan)
    line[at], line[at + 1] = low, high
    out.append(line)
    return tuple(out)


@dataclass
class LiveTrace:
    """Live samples collected while a motion runs, per unit: time [s] and (n,) angle and torque."""

    time: list[float] = field(default_factory=list)
    units: dict[str, tuple[list[float], list[np.ndarray], list[np.ndarray]]] = field(default_factory=dict)

    def append(self, t: float, angles: dict[str, np.ndarray], torques: dict[str, np.ndarray]) -> None:
        if self.time and t <= self.time[-1]:
            return  # the same or an older state: nothing new
        self.time.append(t)
        for unit, angle in angles.items():
            times, unit_angles, unit_torques = self.units.setdefault(unit, ([], [], []))
            times.append(t)
            unit_angles.append(np.asarray(angle, dtype=float))
            unit_torques.append(np.asarray(torques[unit], dtype=float))

    def column(self, signal: str, unit: str, joint: int) -> tuple[np.ndarray, np.ndarray]:
        """(time (M,) [s], values (M,)) of one unit's ``signal`` ("angle" or "torque") at ``joint``."""
        if unit not in self.units:
            return np.zeros(0), np.zeros(0)
        times, angles, torques = self.units[unit]
        rows = angles if signal == "angle" else torques
        return np.asarray(times), np.array([r[joint] for r in rows])


#: Live traces drawn (unit, colour); the live leader only while recording (else it is the recording).
LIVE_UNITS = (("leader", theme.PREVIEW_RGB), ("follower", theme.FOLLOWER_RGB), ("editor", theme.EDITOR_RGB))


def _series() -> tuple[viser.uplot.Series, ...]:
    return (
        viser.uplot.Series(label="t [s]"),
        viser.uplot.Series(label="recorded", stroke=theme.hex_rgb(theme.LEADER_RGB), width=2),
        viser.uplot.Series(
            label="compared", stroke=theme.hex_rgb(theme.COMPARE_RGB), width=1.5, dash=(6.0, 3.0)
        ),
        *(viser.uplot.Series(label=unit, stroke=theme.hex_rgb(rgb), width=1.5) for unit, rgb in LIVE_UNITS),
        viser.uplot.Series(
            label="now", stroke=theme.hex_rgb(theme.CURSOR_RGB), width=2, points={"show": False}
        ),
    )


class PlotPanel:
    """Two uPlot charts (angle [rad], reaction torque [N·m]) of one joint; thread-safe."""

    SIGNALS = (("angle", "angle [rad]"), ("torque", "τ_res [N·m]"))

    def __init__(self, gui: viser.GuiApi, joint_names: list[str], max_points: int = MAX_POINTS) -> None:
        self.joint_names = joint_names
        self.max_points = max_points
        self.joint = 0
        self._lock = threading.Lock()
        self._recorded: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._compared: tuple[np.ndarray, np.ndarray] | None = None  # on the recording's rows
        self.live = LiveTrace()
        self.cursor: float | None = None
        self._dirty = True
        self.sends = 0
        # per chart: its y range's follower and the (y, x) ranges last sent
        self._followed: dict[str, FollowedRange] = {}
        self._ranges: dict[str, tuple[tuple[float, float], tuple[float, float]]] = {}
        empty = (np.zeros(2), *(np.full(2, np.nan) for _ in range(len(LIVE_UNITS) + 3)))
        self.handles = {
            signal: gui.add_uplot(
                data=empty,
                series=_series(),
                title=label,
                scales=self._scales((0.0, 1.0), (-1.0, 1.0)),
                axes=(viser.uplot.Axis(label="t [s]"), viser.uplot.Axis(label=label, size=56)),
                # The colours are the bars' (legend above them): no legend, room for both charts.
                legend=viser.uplot.Legend(show=False),
                height=PLOT_HEIGHT,
            )
            for signal, label in self.SIGNALS
        }

    @staticmethod
    def _scales(x: tuple[float, float], y: tuple[float, float]) -> dict[str, viser.uplot.Scale]:
        # Both ranges fixed from here: the page then never rescales on its own (its relative
        # x-rescaling can get stuck on a degenerate span between two data updates).
        return {
            "x": viser.uplot.Scale(time=False, auto=False, range=x),
            "y": viser.uplot.Scale(auto=False, range=y),
        }

    def _restart_ranges(self) -> None:
        """Other data (recording, joint, comparison, a new motion): the ranges start afresh."""
        self._followed.clear()
        self._ranges.clear()
        self._dirty = True

    def set_recording(
        self, time: np.ndarray | None, angle: np.ndarray | None, torque: np.ndarray | None
    ) -> None:
        """The recorded traces: time (N,) [s], angle and torque (N, n) (None clears them)."""
        with self._lock:
            if time is None:
                self._recorded = None
            else:
                self._recorded = (np.asarray(time), np.asarray(angle), np.asarray(torque))
            self._restart_ranges()

    def set_compare(self, angle: np.ndarray | None, torque: np.ndarray | None, label: str = "") -> None:
        """A second recording's angle and torque (N, n), on the recorded traces' rows (NaN where
        it has none); None clears it."""
        with self._lock:
            self._compared = None if angle is None else (np.asarray(angle), np.asarray(torque))
            self._restart_ranges()

    def set_joint(self, joint: int) -> None:
        with self._lock:
            self.joint = int(joint)
            self._restart_ranges()

    def clear_live(self) -> None:
        with self._lock:
            self.live = LiveTrace()
            self._restart_ranges()

    def add_live(self, t: float, angles: dict[str, np.ndarray], torques: dict[str, np.ndarray]) -> None:
        with self._lock:
            self.live.append(t, angles, torques)
            self._dirty = True

    def set_cursor(self, t: float | None) -> None:
        with self._lock:
            if t != self.cursor:
                self.cursor = t
                self._dirty = True

    def arrays(self, signal: str) -> tuple[np.ndarray, ...]:
        """What the ``signal`` chart shows now: (x, recorded, compared, leader, follower, editor,
        cursor)."""
        j = self.joint
        live_t = np.asarray(self.live.time)
        if self._recorded is not None and len(self._recorded[0]):
            rec_t, rec_angle, rec_torque = self._recorded
            idx = stride_indices(len(rec_t), self.max_points)
            grid = rec_t[idx]
            if len(live_t) and live_t[-1] > grid[-1]:
                extra = live_t[live_t > grid[-1]]
                grid = np.concatenate([grid, extra[stride_indices(len(extra), self.max_points // 4)]])
            values = (rec_angle if signal == "angle" else rec_torque)[:, j]
            recorded = on_grid(grid, rec_t, values)
            compared = np.full(grid.shape, np.nan)
            if self._compared is not None:
                other = (self._compared[0] if signal == "angle" else self._compared[1])[:, j]
                has = np.isfinite(other)
                # on the recording's rows: NaN (not covered) stays NaN on the grid
                compared = on_grid(grid, rec_t, np.where(has, other, 0.0))
                compared[on_grid(grid, rec_t, has.astype(float)) < 1.0] = np.nan
        else:
            grid = live_t[stride_indices(len(live_t), self.max_points)] if len(live_t) else np.zeros(0)
            recorded = compared = np.full(grid.shape, np.nan)
        live = [on_grid(grid, *self.live.column(signal, unit, j)) for unit, _ in LIVE_UNITS]
        if len(grid) < 2:
            return (np.zeros(2), *(np.full(2, np.nan) for _ in range(len(LIVE_UNITS) + 3)))
        return with_cursor(grid, [recorded, compared, *live], self.cursor)

    def refresh(self, now: float | None = None) -> bool:
        """Send the charts if anything changed since the last send; True when sent. ``now`` [s]:
        a monotonic clock's time (default: now), which paces a narrowing of the y range."""
        now = time.monotonic() if now is None else now
        with self._lock:
            if not self._dirty:
                return False
            self._dirty = False
            data = {signal: self.arrays(signal) for signal, _ in self.SIGNALS}
            ranges = {}
            for signal, arrays in data.items():
                followed = self._followed.setdefault(signal, FollowedRange())
                ranges[signal] = (followed.follow(list(arrays[1:-1]), now), x_range(arrays[0]))
            changed = {s: r for s, r in ranges.items() if self._ranges.get(s) != r}
            self._ranges.update(changed)
        for signal, handle in self.handles.items():
            if signal in changed:  # a change of the scales rebuilds the chart in the page
                y, x = changed[signal]
                handle.scales = self._scales(x, y)
            handle.data = data[signal]
        self.sends += 1
        return True
