"""Force bars: per joint, the recorded leader torque τ_l, the live follower τ_f and editor τ_e.

The three bars of a joint share one scale (so they compare), drawn from a centre line at zero;
the recorded torque's next ``horizon`` seconds are previewed on the leader's lane as a light band
(its range) with a tick where it will be at the horizon, so the operator sees a force coming.
Rendered as plain HTML (no script) in one GUI element, rebuilt a few times a second. A joint
takes :data:`ROW_PX` of height, so all eight of the CRANE-X7's fit beside the status in the
left panel of a 1280 × 800 page without scrolling (measured in Chromium: tests/ui/test_browser.py).
"""

from __future__ import annotations

import html
from dataclasses import dataclass

import numpy as np

from retouch_console.ui import theme

#: Smallest half-width of a joint's scale [N·m], so a joint at rest does not magnify noise.
MIN_SCALE = 0.05
#: Height of a joint's track [px]: three 4 px lanes, 5 px apart.
TRACK_PX = 16
#: Height of a joint's line of numbers under its track [px].
NUMBERS_PX = 9
#: A joint's height on the page [px]: its track, its numbers and 1 px between.
ROW_PX = TRACK_PX + NUMBERS_PX + 1
#: (unit, label, colour) of each lane, top to bottom.
LANES = (
    ("leader", "τl", theme.LEADER_RGB),
    ("follower", "τf", theme.FOLLOWER_RGB),
    ("editor", "τe", theme.EDITOR_RGB),
)


@dataclass(frozen=True)
class Preview:
    """The recorded torque over the next horizon [N·m], per joint: range low/high and the end value."""

    low: np.ndarray
    high: np.ndarray
    end: np.ndarray


def preview(time: np.ndarray, torque: np.ndarray, t: float, horizon: float) -> Preview | None:
    """The recorded ``torque`` (N, n) over ``[t, t + horizon]`` s of ``time`` (N,); None past the end."""
    if len(time) == 0 or t > time[-1]:
        return None
    start = int(np.searchsorted(time, t, side="left"))
    stop = int(np.searchsorted(time, t + horizon, side="right"))
    window = torque[start : max(stop, start + 1)]
    return Preview(low=window.min(axis=0), high=window.max(axis=0), end=window[-1])


def joint_scales(recorded: np.ndarray | None, n_joints: int) -> np.ndarray:
    """Half-width of each joint's track [N·m]: 1.25 × the recording's peak |τ|, at least MIN_SCALE."""
    if recorded is None or len(recorded) == 0:
        return np.full(n_joints, 10 * MIN_SCALE)
    return np.maximum(1.25 * np.abs(recorded).max(axis=0), MIN_SCALE)


def _position(value: float, scale: float) -> float:
    """Where ``value`` sits on a track of half-width ``scale``, in % from its left end (clipped)."""
    return float(np.clip(value / scale, -1.0, 1.0) + 1.0) * 50.0


def _span(value: float, scale: float) -> tuple[float, float, bool]:
    """Left edge and width of a bar from zero to ``value`` in % of the track; True when clipped."""
    fraction = value / scale
    clipped = abs(fraction) > 1.0
    fraction = float(np.clip(fraction, -1.0, 1.0))
    left = 50.0 + min(fraction, 0.0) * 50.0
    return left, abs(fraction) * 50.0, clipped


def bars_html(
    joint_names: list[str],
    scale: np.ndarray,
    torques: dict[str, np.ndarray | None],
    ahead: Preview | None = None,
    horizon: float = 0.5,
) -> str:
    """The bars as HTML. ``torques`` maps "leader", "follower", "editor" to (n,) [N·m] or None;
    ``ahead`` is the preview over the next ``horizon`` seconds."""
    rows = []
    legend = " ".join(
        f'<span style="color:{theme.hex_rgb(rgb)};font-weight:600">■ {label}</span>'
        for _, label, rgb in LANES
    )
    preview_colour = theme.hex_rgb(theme.PREVIEW_RGB)
    legend += f' <span style="color:{preview_colour};font-weight:600">■ τl next {horizon:g} s</span>'
    legend += ' <span style="color:#666">· reaction torque [N·m], scale ±N·m per joint</span>'
    rows.append(f'<div style="font-size:11px;margin-bottom:4px">{legend}</div>')
    for j, name in enumerate(joint_names):
        s = float(scale[j])
        lanes = []
        numbers = []
        for lane, (unit, label, rgb) in enumerate(LANES):
            values = torques.get(unit)
            top = 1 + lane * 5
            if unit == "leader" and ahead is not None:
                band_left = _position(float(ahead.low[j]), s)
                band_right = _position(float(ahead.high[j]), s)
                tick = _position(float(ahead.end[j]), s)
                lanes.append(
                    f'<div style="position:absolute;top:{top - 1}px;height:7px;left:{band_left:.1f}%;'
                    f"width:{max(band_right - band_left, 0.6):.1f}%;"
                    f'background:{theme.css_rgba(theme.PREVIEW_RGB, 0.55)}"></div>'
                    f'<div style="position:absolute;top:{top - 2}px;height:9px;left:calc({tick:.1f}% - 1px);'
                    f'width:2px;background:{theme.hex_rgb(theme.LEADER_RGB)}"></div>'
                )
            if values is None:
                numbers.append(f'<span style="color:#999">{label} –</span>')
                continue
            v = float(values[j])
            left, width, clipped = _span(v, s)
            edge = ";border-right:2px solid #d00" if clipped and v > 0 else ""
            edge = ";border-left:2px solid #d00" if clipped and v < 0 else edge
            lanes.append(
                f'<div style="position:absolute;top:{top}px;height:4px;left:{left:.1f}%;width:{width:.1f}%;'
                f'background:{theme.hex_rgb(rgb)}{edge}"></div>'
            )
            numbers.append(f'<span style="color:{theme.hex_rgb(rgb)}">{label} {v:+.2f}</span>')
        rows.append(
            f'<div data-joint="J{j + 1}" style="margin-top:1px">'
            '<div style="display:flex;align-items:center;gap:6px">'
            f'<div style="width:112px;font-size:11px;line-height:{TRACK_PX}px;overflow:hidden;'
            f'white-space:nowrap" title="{html.escape(name)}">J{j + 1} {html.escape(name)}</div>'
            f'<div style="position:relative;flex:1;height:{TRACK_PX}px;background:#f1f3f5;border-radius:3px">'
            '<div style="position:absolute;left:50%;top:0;bottom:0;width:1px;background:#868e96"></div>'
            + "".join(lanes)
            + "</div>"
            f'<div style="width:58px;font-size:10px;text-align:right;color:#666">±{s:.2g} N·m</div>'
            "</div>"
            f'<div style="font-size:9px;line-height:{NUMBERS_PX}px;height:{NUMBERS_PX}px;margin-left:118px;'
            'display:flex;gap:8px">' + "".join(numbers) + "</div></div>"
        )
    return '<div style="font-family:sans-serif">' + "".join(rows) + "</div>"
