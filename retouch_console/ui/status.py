"""The status lines: above the force bars what the operator acts on (mode, time, the recording's
instant, safety); below them the loop's details (backend, rate, jitter, misses, who holds control),
so the bars of every joint stay in view above the fold."""

from __future__ import annotations

from retouch_console.backend.runtime import Mode, Phase, StateSnapshot
from retouch_console.ui.text import as_markdown_text

#: The next step the status names during and after a safe stop (the arms lie where they fell).
NEXT_STEP = {
    "stopping": "the arms are damped, then their torque goes off",
    "off": "next: **Reset safety**, then **Home** to bring the arms up slowly",
}


def head_markdown(
    state: StateSnapshot,
    shown: tuple[str, float, float] | None = None,
    *,
    saving: float | None = None,
    take: float | None = None,
) -> str:
    """Mode, phase and time, safety, and the recording's instant (or the take during Record).

    shown: the recording the page shows (name, time [s] and duration [s], in the recording's
    own time: the scrubbed instant when idle, the replayed one in Play and ReTouch); None = none.
    During Record the take is named instead: the selected recording plays no part in it.
    saving: seconds since a take ended that is still being saved (None: none is); take: the Record
    take's own seconds so far (None: it has not begun, the leader not held yet).
    """
    # The loop's words (a phase, a safe stop's reason) may quote a recording's: escaped as text.
    phase = f" ({as_markdown_text(state.phase)})" if state.phase not in (Phase.NONE, Phase.RUN) else ""
    safety = state.safety.state.upper()
    if state.safety.state != "ok":
        reason = as_markdown_text(state.safety.reason or "")
        safety = f"<span style='color:#c92a2a'>**{as_markdown_text(safety)}**</span>: {reason}"
    elif state.safety.reason:
        safety += f" (last trip: {as_markdown_text(state.safety.reason)})"
    # the mode's own seconds, named so (the recording's instant is its line's "at t / duration")
    lines = [f"**Mode** {state.mode}{phase} for {state.mode_time:.1f} s · **Safety** {safety}"]
    if state.safety.state in NEXT_STEP:
        lines.append(NEXT_STEP[state.safety.state])
    if saving is not None:
        saving_line = "<span style='color:#e67700'>**Saving the take…**</span>"
        lines.append(f"{saving_line} {saving:.0f} s (it opens here when saved)")
    if state.mode == Mode.RECORD:
        so_far = "not started" if take is None else f"{take:.1f} s"
        lines.append(f"**Take** {so_far} · bilateral, leader → follower")
    elif shown is not None:
        name, t, duration = shown
        name = as_markdown_text(name)
        wall = ""
        if state.mode.replays and state.speed != 1.0:
            wall = f" (wall {state.recording_time:.2f} / {state.recording_duration:.2f} s)"
        lines.append(
            f"**Recording** {name} at {t:.2f} / {duration:.2f} s{wall} · speed ×{state.speed:g}"
            f" · α {state.alpha:.2f}"
        )
    if not state.running:
        lines.append("<span style='color:#c92a2a'>**the control loop is not running**</span>")
    return "  \n".join(lines)


def loop_markdown(state: StateSnapshot, holder: int | None, n_clients: int) -> str:
    """Backend, loop rate, period error and misses since the start, who holds control."""
    stats = state.stats
    pacing = "paced" if stats.paced else "as fast as possible"
    who = "nobody" if holder is None else f"client {holder}"
    return "  \n".join(
        [
            f"**Backend** {as_markdown_text(state.backend)} · loop {stats.rate_hz:.0f} Hz"
            f" ({pacing}, {as_markdown_text(stats.scheduler)})",
            f"**Period error** p50 {stats.period_error_p50_ms:.3f} ms"
            f" · p99 {stats.period_error_p99_ms:.3f} ms · max {stats.period_error_max_ms:.3f} ms"
            f" · **misses** {stats.misses}"
            " since start (ticks late by over a period: the machine was busy; a simulated arm just waits)",
            f"**Control** {who} · {n_clients} connected",
        ]
    )
