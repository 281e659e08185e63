"""The status lines: mode, time, backend, loop rate and jitter, misses, safety, who holds control."""

from __future__ import annotations

from retouch_console.backend.runtime import StateSnapshot


def status_markdown(state: StateSnapshot, holder: int | None, n_clients: int) -> str:
    """The status block as markdown, from one runtime state snapshot."""
    phase = f" ({state.phase})" if state.phase and state.phase != "run" else ""
    lines = [f"**Mode** {state.mode}{phase} · **t** {state.mode_time:.1f} s"]
    if state.recording:
        lines.append(
            f"**Recording** {state.recording} at {state.recording_time:.2f} / "
            f"{state.recording_duration:.2f} s · speed ×{state.speed:g} · α {state.alpha:.2f}"
        )
    stats = state.stats
    pacing = "paced" if stats.paced else "as fast as possible"
    lines.append(f"**Backend** {state.backend} · loop {stats.rate_hz:.0f} Hz ({pacing}, {stats.scheduler})")
    lines.append(
        f"**Period error** p50 {stats.period_error_p50_ms:.3f} ms · p99 {stats.period_error_p99_ms:.3f} ms"
        f" · max {stats.period_error_max_ms:.3f} ms · **misses** {stats.misses}"
    )
    safety = state.safety.state.upper()
    if state.safety.state != "ok":
        safety = f"<span style='color:#c92a2a'>**{safety}**</span>: {state.safety.reason or ''}"
    elif state.safety.reason:
        safety += f" (last trip: {state.safety.reason})"
    lines.append(f"**Safety** {safety}")
    who = "nobody" if holder is None else f"client {holder}"
    lines.append(f"**Control** {who} · {n_clients} connected")
    if not state.running:
        lines.append("<span style='color:#c92a2a'>**the control loop is not running**</span>")
    return "  \n".join(lines)
