"""The status lines: mode, time, backend, loop rate and jitter, misses, safety, who holds control."""

from __future__ import annotations

from retouch_console.backend.runtime import Mode, StateSnapshot


def status_markdown(
    state: StateSnapshot,
    holder: int | None,
    n_clients: int,
    shown: tuple[str, float, float] | None = None,
) -> str:
    """The status block as markdown, from one runtime state snapshot.

    shown: the recording the page shows (name, time [s] and duration [s], in the recording's
    own time: the scrubbed instant when idle, the replayed one in Play and ReTouch); None = none.
    During Record the take is named instead: the selected recording plays no part in it.
    """
    phase = f" ({state.phase})" if state.phase and state.phase != "run" else ""
    lines = [f"**Mode** {state.mode}{phase} · **t** {state.mode_time:.1f} s"]
    if state.mode == Mode.RECORD:
        take = "not started" if phase else f"{state.mode_time:.1f} s"
        lines.append(f"**Take** {take} · bilateral, leader → follower")
    elif shown is not None:
        name, t, duration = shown
        wall = ""
        if state.mode.replays and state.speed != 1.0:
            wall = f" (wall {state.recording_time:.2f} / {state.recording_duration:.2f} s)"
        lines.append(
            f"**Recording** {name} at {t:.2f} / {duration:.2f} s{wall} · speed ×{state.speed:g}"
            f" · α {state.alpha:.2f}"
        )
    stats = state.stats
    pacing = "paced" if stats.paced else "as fast as possible"
    lines.append(f"**Backend** {state.backend} · loop {stats.rate_hz:.0f} Hz ({pacing}, {stats.scheduler})")
    lines.append(
        f"**Period error** p50 {stats.period_error_p50_ms:.3f} ms · p99 {stats.period_error_p99_ms:.3f} ms"
        f" · max {stats.period_error_max_ms:.3f} ms · **misses** {stats.misses}"
        " since start (ticks late by over a period: the machine was busy; a simulated arm just waits)"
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
