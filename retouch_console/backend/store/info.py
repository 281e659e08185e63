"""What a listing shows about a recording (from metadata alone) and what ``inspect`` prints."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from retouch_console.backend.store.cameras import camera_lines
from retouch_console.backend.store.recording import Recording, RecordingMeta


@dataclass(frozen=True)
class RecordingInfo:
    """One entry of a listing. When the file cannot be read, ``error`` says why (one line) and
    the other fields that need the file are None; the listing never fails for one bad file.

    n_samples: rows; rate [Hz]; duration [s] = n_samples / rate; size [B] of the file.
    """

    name: str
    path: Path
    size: int
    meta: RecordingMeta | None = None
    rate: float | None = None
    n_samples: int | None = None
    units: tuple[str, ...] = ()
    joint_names: tuple[str, ...] = ()
    error: str | None = None

    @property
    def duration(self) -> float | None:
        if self.n_samples is None or self.rate is None:
            return None
        return self.n_samples / self.rate


LIST_HEADER = f"{'name':<36} {'duration':>9} {'rate':>7} {'speed':>6}  {'origin':<10} {'parent':<28} created"


def list_line(info: RecordingInfo) -> str:
    """One row of ``retouch-console list`` (columns of :data:`LIST_HEADER`)."""
    if info.error is not None or info.meta is None:
        return f"{info.name:<36} error: {info.error}"
    m = info.meta
    # a take a safe stop cut short says why ("safe stop: <reason>" is its outcome)
    flag = f" (incomplete{': ' + m.outcome if m.outcome else ''})" if m.incomplete else ""
    return (
        f"{info.name:<36} {info.duration:>8.2f}s {info.rate:>5.0f}Hz {m.speed_factor:>5.3g}x"
        f"  {m.operation:<10} {m.parent or '-':<28} {m.created}{flag}"
    )


def summary_lines(rec: Recording, path: Path) -> list[str]:
    """``inspect``: metadata, lineage, shapes, and each joint's range of the follower's command."""
    m = rec.meta
    lines = [
        f"name        {m.name}",
        f"file        {path} ({path.stat().st_size / 1e6:.2f} MB)",
        f"duration    {rec.duration:.3f} s, {rec.n_samples} samples at {rec.rate:g} Hz"
        f" (time {rec.time[0]:.3f} .. {rec.time[-1]:.3f} s)",
        f"units       {', '.join(rec.units)}; joints {len(rec.joint_names)}: {', '.join(rec.joint_names)}",
        f"origin      {m.operation}"
        + (f" from {m.parent}" if m.parent else "")
        + f", speed ×{m.speed_factor:g}",
        f"robot       {m.robot} on {m.backend}, controller {m.controller}"
        + (f", alpha {m.alpha:g} at the start" if m.alpha is not None else "")
        + (
            f"; alpha per tick {float(rec.alpha.min()):g} .. {float(rec.alpha.max()):g}"
            if rec.alpha is not None
            else ""
        ),
        f"created     {m.created} by retouch-console {m.software_version}",
        f"outcome     {m.outcome or 'unknown'}" + ("; INCOMPLETE (take cut short)" if m.incomplete else ""),
    ]
    lines += edit_lines(rec)
    lines += camera_lines(path, rec.duration)  # a camera's frames, and a sparse one's warning
    if m.params:
        lines.append("params      " + ", ".join(f"{k}={_short(v)}" for k, v in m.params.items()))
    lines.append(f"{'joint':<20} {'θ_cmd min':>10} {'max':>8} [rad]  {'|τ_cmd| max':>11} [N·m]")
    angle, torque = rec.command.angle, np.abs(rec.command.torque)
    for j, joint in enumerate(rec.joint_names):
        low, high, peak = angle[:, j].min(), angle[:, j].max(), torque[:, j].max()
        lines.append(f"{joint:<20} {low:>10.3f} {high:>8.3f}        {peak:>11.3f}")
    return lines


def edit_lines(rec: Recording) -> list[str]:
    """The edit's own lineage (segment, edit speed, blend, profile), the provenance arrays and
    the chain of earlier steps, for ``inspect``."""
    m, lines = rec.meta, []
    if m.segment is not None:
        lines.append(
            f"segment     {m.segment[0]:g}-{m.segment[1]:g} s edited at ×{m.edit_speed:g},"
            f" blend {m.blend:g} s, pre-roll {m.pre_roll:g} s, post-roll {m.post_roll:g} s"
        )
    if m.policy:
        lines.append(f"led by      policy '{m.policy}'")
    if m.alpha_schedule:
        lines.append(f"alpha(t)    {m.alpha_schedule}")
    if m.speed_profile:
        lines.append(f"profile     {m.speed_profile} (borders {m.profile_border:g} s)")
    if rec.edited is not None:
        lines.append(f"edited      {int(rec.edited.sum())} of {rec.n_samples} rows ({rec.edited.mean():.1%})")
    if rec.source_time is not None:
        lines.append(f"source time {rec.source_time[0]:.3f} .. {rec.source_time[-1]:.3f} s of the parent")
    for i, step in enumerate(m.history(), 1):
        extra = ", ".join(
            f"{k} {_short(step[k])}" for k in ("segment", "edit_speed", "speed_profile") if k in step
        )
        lines.append(
            f"history {i:<3} {step.get('name')}: {step.get('operation')}" + (f" ({extra})" if extra else "")
        )
    return lines


def _short(value: object) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(f"{v:g}" if isinstance(v, float) else str(v) for v in value) + "]"
    return f"{value:g}" if isinstance(value, float) else str(value)
