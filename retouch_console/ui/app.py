"""The console: a viser server over the runtime's door and the recording store.

:class:`ConsoleApp` owns the page (scene, bars, plots, controls, status, clients) and one
update thread that reads the runtime's latest state ``frame_rate`` times a second and sends
what changed: arm poses every frame, bars and the timeline at ``slow_rate``, the plots at
``plot_rate``, the status at a few hertz. A frame's messages go out as one batch (viser's
atomic block), which the page applies together, in one render; a changed camera frame (at
``slow_rate`` at most) follows the batch.

Every operator action is a method taking the acting client's id (``None`` = the console
itself: scripts and headless tests drive the console through these methods). An action that
cannot be done now is refused with a one-line message, shown to that client as a
notification and written to the log; nothing an action raises stops the console.

The console decides on the loop's typed events (``StateSnapshot.events``, ``Reply.events``:
a take saved, a refusal no reply told, a safe stop), never on the words of its messages, which
it only shows and logs.

The UI renders state and sends commands; it never computes control and never reaches inside
the loop (the loop runs in its own process behind :class:`Runtime`).
"""

from __future__ import annotations

import logging
import math
import re
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field

import mujoco
import numpy as np
import viser

from retouch_console.backend.runtime import (
    Command,
    EventKind,
    LoopEvent,
    Mode,
    Phase,
    Reply,
    ResetSafety,
    Runtime,
    SetAlpha,
    SetHandTarget,
    SetMode,
    SetSpeed,
    StateSnapshot,
    Stop,
)
from retouch_console.backend.runtime.engine import HOME_VELOCITY_FRACTION
from retouch_console.errors import RefusedError, RetouchError
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import SceneBuilder
from retouch_console.ui import bars, checks
from retouch_console.ui.access import guard_of
from retouch_console.ui.camera_panel import CameraPanel
from retouch_console.ui.clients import ControlArbiter
from retouch_console.ui.compare import ComparePanel
from retouch_console.ui.controls import Controls
from retouch_console.ui.drags import BACK, DRIVE, IGNORE, RELEASE, TELL, Drag, ignored_line
from retouch_console.ui.drags import step as drag_step
from retouch_console.ui.force_arrows import ForceArrows
from retouch_console.ui.host import Outcome
from retouch_console.ui.library import LibraryPanel, origin_label
from retouch_console.ui.loop_events import make_loop_safe
from retouch_console.ui.plots import PlotPanel
from retouch_console.ui.policy_panel import PolicyPanel
from retouch_console.ui.push_pad import ESTOP_KEY_NAME, PushPad
from retouch_console.ui.scene import ConsoleScene
from retouch_console.ui.segment_panel import SegmentPanel, edited_ranges
from retouch_console.ui.status import head_markdown, loop_markdown
from retouch_console.ui.text import MAX_MESSAGE, as_markdown_text, plain_text

log = logging.getLogger("retouch_console.ui")
_NUMBERS = re.compile(r"-?\d+(?:\.\d+)?")  # a refusal's figures (told once per drag, whatever they are)

#: Seconds of the recorded force previewed on the force bars.
PREVIEW_SECONDS = 0.5
#: Seconds a safe stop's message waits for the take it cut short to be saved, so that one
#: message says both (the status shows the safe stop at once).
STOP_SAVE_WAIT = 3.0
#: Seconds without a new state after which the page itself says it is stale (disconnected, or
#: the console stalled): the page's CSS shows it, so it shows even when nothing arrives.
STALE_SECONDS = 3.0
#: The longest a script's Save or Stop (client None) waits for its take's file [s]; a page's
#: returns at once and the update thread opens the take when it is saved.
SCRIPT_SAVE_WAIT = 120.0
SAVING_LINE = "saving the take…; it opens here when it is saved"
#: What Reset safety says next (the arms lie where the safe stop left them).
RESET_NEXT = (
    "safety reset: the arms hold where they are; press Home to bring them up slowly"
    f" (every joint within {HOME_VELOCITY_FRACTION:.0%} of its velocity limit)"
)


def page_style(estop_uuid: str) -> str:
    """The console's CSS (one ``<style>`` in the page): the e-stop's dock region above viser's
    popups (a plot's or image's full view: Mantine modals at z-index 200; lists and tooltips at
    300 and up stay above the dock), and above the command palette while it is open (Ctrl+K:
    its overlay, there only while it is open, is at 9999), those popups beside the left
    dock rather than across it, and the stale-state line that shows itself after
    :data:`STALE_SECONDS`."""
    button = f'[id="{estop_uuid}"]'
    dock = f"[data-dock-region]:has({button}),[data-floating-window]:has({button})"
    palette_open = "body:has(.mantine-Spotlight-overlay)"  # the root is always there; this only when open
    return (
        "<style>"
        f"{dock}{{z-index:250 !important}}"
        f"{palette_open} :is({dock}){{z-index:10000 !important}}"
        ".mantine-Modal-inner{justify-content:flex-end !important}"
        "@keyframes retouch-stale{to{visibility:visible}}"
        ".retouch-stale{visibility:hidden;color:#c92a2a;font-weight:600;font-size:12px;"
        f"animation:retouch-stale 0s linear {STALE_SECONDS:g}s forwards}}"
        "</style>"
    )


def clock_html(state: StateSnapshot) -> str:
    """The state's stamp, and the stale line: the page replaces this with every new state (each
    has its own time), which restarts the line's hidden wait; a page that gets none shows it."""
    return (
        f'<div style="font-size:10px;color:#868e96" data-state-wall="{state.wall_time:.4f}">'
        f"state t {state.time:.3f} s</div>"
        f'<div class="retouch-stale" data-stale>no new state for {STALE_SECONDS:g} s: this page lost the '
        "console or the console stalled. Reload the page; until it updates again its buttons and "
        "keys, the e-stop's included, may not reach the robot</div>"
    )


@dataclass
class PendingSave:
    """A take that ended and is being written by the runtime's recorder."""

    before: str | None  #: the runtime's last saved name before it ended
    since: float  #: when it ended [monotonic s]


@dataclass
class Loaded:
    """The selected recording as the console shows it: the follower's command values over time.

    The command values are what motion copying and ReTouch replay as the leader, so they are
    "the recorded leader": angle (N, n) [rad] and torque τ_cmd (N, n) [N·m] at ``time`` (N,) [s].
    ``recording``: the store's ``Recording`` as it was loaded, which the loop is handed again
    after a safe stop (the file is not read twice).
    """

    name: str
    time: np.ndarray
    angle: np.ndarray
    torque: np.ndarray
    meta: object
    duration: float
    recording: object = None

    def index(self, t: float) -> int:
        return int(np.clip(np.searchsorted(self.time, t), 0, len(self.time) - 1))


@dataclass
class ConsoleEvents:
    """What the console told its users, newest last (level, message), for the log and tests."""

    items: list[tuple[str, str]] = field(default_factory=list)

    def add(self, level: str, message: str) -> None:
        self.items.append((level, message))
        del self.items[:-200]


@dataclass(frozen=True)
class FrameTiming:
    """One console frame's timing, for who measures the console (see :meth:`ConsoleApp.on_frame`)."""

    read_at: float  #: wall clock when the frame read the runtime's state [s]
    state_wall_time: float  #: the loop's wall-clock stamp on that state [s]
    python_seconds: float  #: the frame's own Python time [s]


#: What became of a take that ended (the newest of these tells a Stop that found it ended).
TAKE_OUTCOMES = (EventKind.TAKE_SAVED, EventKind.SAVING, EventKind.TAKE_NOT_SAVED)
#: Events whose line the console tells by itself (a save, a safe stop): the loop's is only logged.
QUIET = (EventKind.TAKE_SAVED, EventKind.SAVING, EventKind.SAFE_STOP)


def loop_error(event: LoopEvent) -> bool:
    """The loop says something was refused or lost that no reply reports (a mode refused at
    the end of its ease-in, a fire-and-forget command, a take the recorder could not save):
    the console must tell it as an error, not only log it."""
    return event.kind in (EventKind.REFUSED, EventKind.TAKE_NOT_SAVED)


def first(events: tuple[LoopEvent, ...], kind: EventKind) -> LoopEvent | None:
    """The first of ``events`` of ``kind``, or None."""
    return next((e for e in events if e.kind == kind), None)


def compose(pos_a, quat_a, pos_b, quat_b) -> tuple[np.ndarray, np.ndarray]:
    """Pose a ∘ b (positions [m], quaternions wxyz): b expressed in a's parent frame."""
    rotated = np.empty(3)
    mujoco.mju_rotVecQuat(rotated, np.asarray(pos_b, dtype=float), np.asarray(quat_a, dtype=float))
    quat = np.empty(4)
    mujoco.mju_mulQuat(quat, np.asarray(quat_a, dtype=float), np.asarray(quat_b, dtype=float))
    return np.asarray(pos_a, dtype=float) + rotated, quat


class ConsoleApp:
    """The operator console on a running :class:`Runtime` and a recording store.

    server: the viser server to draw on. scene: the builder of the follower's scene (the
    runtime's ``RuntimeOptions.scene``), drawn as the world; None draws a grid only.
    """

    def __init__(
        self,
        runtime: Runtime,
        store,
        server: viser.ViserServer,
        config: RobotConfig,
        *,
        scene: SceneBuilder | None = None,
        frame_rate: float = 30.0,
        slow_rate: float = 10.0,
        plot_rate: float = 5.0,
    ) -> None:
        self.runtime, self.store, self.server, self.config = runtime, store, server, config
        # Every frame a page sends is screened before viser applies it (ui/guard.py); a server
        # without a guard is refused: the console never serves unguarded.
        self.guard = guard_of(server)
        # every thread that updates the page (this one, viser's pool) wakes its senders safely
        make_loop_safe(server)
        self.guard.attach(
            lambda client: self.arbiter.may_act(client),
            tell=lambda client, reason: self._tell(
                client, "error", f"client {self.arbiter.holder} holds control; press 'Take control' first"
            ),
        )
        self._estop_presses: deque[int | None] = deque()  # pressed, its page work not done yet
        self.frame_period, self.slow_period = 1.0 / frame_rate, 1.0 / slow_rate
        # Plots resend whole windows (tens of kB) and redraw two charts: half the bars' rate
        # reads as smoothly and halves what the page spends on them.
        self.plot_every = max(1, round(slow_rate / plot_rate))
        self._slow_count = 0
        self.events = ConsoleEvents()
        self.arbiter = ControlArbiter()
        self.loaded: Loaded | None = None
        #: the trained policy that leads Play and ReTouch instead of a recording (None: a recording)
        self.leading_policy: str | None = None
        self.scrub_time = 0.0
        self.gripper: float | None = None  # 0 open .. 1 closed; None leaves the gripper free
        self.holding = False  # the virtual hand holds a target (a drag, a gripper command)
        # The last accepted speed factor and α: what Play, ReTouch and Speed up use (a widget's
        # value is the page's, possibly refused).
        self.speed_factor = 1.0
        self.alpha_value = float(config.control.alpha)
        self.max_hand_distance = checks.REACH_FACTOR * checks.reach(config)
        self._hand_target: tuple[np.ndarray, np.ndarray] | None = None  # the last accepted drag
        self._drags: dict[int | None, Drag] = {}  # client id -> its drag of the handle (drags.py)
        # client id -> the refusal its drag was last told (a pointer move repeats it: told once)
        self._drag_refusals: dict[int | None, str] = {}
        self.frames = 0  # frames in which at least one arm pose was sent
        self._frame_listeners: list[Callable[[FrameTiming], None]] = []
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._client_widgets: dict[int, tuple] = {}
        self._folder_lock = threading.Lock()  # clients connecting at once add widgets one by one
        self._last_mode = Mode.IDLE
        self._last_phase = Phase.NONE
        self._stop_pending: tuple[str, float] | None = None  # a safe stop's line, until [monotonic s]
        self._last_saved: str | None = None
        self._last_safety: tuple[str, str | None] = ("ok", None)
        self._last_message: str | None = None
        self._unit_base: dict[str, tuple[np.ndarray, np.ndarray]] = {}
        self._saving: PendingSave | None = None  # a take being saved (Save answered "saving…")
        self.last_save_line: str | None = None  # what the last save told (a script's Save returns it)
        self._last_save_ok = True  # the last save's outcome: saved (else its take was not saved)
        self._take_t0: float | None = None  # mode time [s] at which the Record take began

        server.gui.configure_theme(
            show_share_button=False, control_width="medium", brand_color=(40, 120, 230)
        )
        server.gui.set_panel_label("ReTouch console")
        server.initial_camera.position = (0.78, -0.58, 0.52)
        server.initial_camera.look_at = (0.2, 0.0, 0.2)
        state = runtime.state()
        self.state = state
        self._last_saved = state.last_saved
        # the newest loop event acted on: those before the console started are not its own
        self._seen_event = state.events[-1].number if state.events else 0
        self._read_bases(state)
        base_pos, base_quat = self._unit_base.get("follower", (np.zeros(3), np.array([1.0, 0, 0, 0])))
        self.scene = ConsoleScene(server, config, base_position=tuple(base_pos), base_wxyz=tuple(base_quat))
        if scene:
            self._draw_world(scene)
        self.scene.on_handle_move(lambda p, q, client, phase: self.move_hand(p, q, client, phase))

        self.side = server.gui.add_panel()
        with self.side.add_tab("Console", viser.Icon.ROBOT):
            self.estop = server.gui.add_button(
                "EMERGENCY STOP",
                color="red",
                icon=viser.Icon.HAND_STOP,
                hint=f"safe stop now, in any mode (key: {ESTOP_KEY_NAME})",
            )
            self.style = server.gui.add_html(page_style(self.estop._impl.uuid))
            self.status = server.gui.add_markdown("")
            self.bars = server.gui.add_html("")
            # the loop's details and the state's stamp below the bars: every joint's bar stays in view
            self.loop_status = server.gui.add_markdown("")
            self.clock = server.gui.add_html("")
        with self.side.add_tab("Library", viser.Icon.BOOKS):
            self.library = LibraryPanel(server.gui, self)
            self.policies = PolicyPanel(server.gui, self)
        self.plots_panel = server.gui.add_panel()
        with self.plots_panel.add_tab("Plots", viser.Icon.CHART_LINE) as plots_tab:
            self.plots = PlotPanel(server.gui, config.joint_names)
        with self.plots_panel.add_tab("Cameras", viser.Icon.CAMERA):
            # the runtime's door gives the live frames (camera_names, latest_camera_frame)
            self.cameras = CameraPanel(server.gui, self, runtime)
        self.controls = Controls(server.gui, self)
        self.segment = SegmentPanel(server.gui)
        self.compare = ComparePanel(
            server.gui, self.scene, self.plots, store, config.joint_names, on_choose=self.set_compare
        )
        with plots_tab:
            self.compare.add_lane(server.gui)
        self.push_pad = PushPad(server.gui, self)
        self.force_arrows = ForceArrows(server, config, tuple(base_pos), tuple(base_quat))
        with self.controls.view_folder:
            self.force_arrows.add_widgets(server.gui)
        # The e-stop button and its key act on the web server's receiving thread, before viser's
        # thread pool and without any lock of the console (guard.on_press).
        self.guard.on_press(self.estop, self._press_estop)
        self.guard.on_press(self.push_pad.estop_command, self._press_estop)
        server.gui.main_panel.dock_right()
        self.side.dock_left()
        self.side.set_width(430)
        self.plots_panel.dock_below(self.side)

        server.on_client_connect(self._on_connect)
        server.on_client_disconnect(self._on_disconnect)
        self.refresh_recordings(None)
        if self.recording_names:
            self.select(self.latest_name(), None)
        self._render_idle()

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the update thread."""
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="console-update", daemon=True)
        self._thread.start()

    def close(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(2.0)

    def _run(self) -> None:
        next_slow = next_status = 0.0
        next_frame = time.monotonic()
        while not self._stop.is_set():
            started = time.monotonic()
            # Frames keep a fixed schedule (waits oversleep; a late frame does not shift the rest).
            next_frame = max(next_frame + self.frame_period, started)
            try:
                self.frame(slow=started >= next_slow, status=started >= next_status)
            except Exception:  # the page must outlive any bug in one frame
                log.exception("console update failed")
            if started >= next_slow:
                next_slow = started + self.slow_period
            if started >= next_status:
                next_status = started + 0.25
            self._stop.wait(max(0.0, next_frame - time.monotonic()))

    # ---------------------------------------------------------------------------- a frame
    def frame(self, *, slow: bool = True, status: bool = True) -> None:
        """Read the runtime's state and send what changed (one update of the page)."""
        started = time.perf_counter()
        with self._lock:
            # Read under the lock: a state read before an action that waited for a newer one
            # (Save waits for its take) would undo it (re-open an older take, select it again).
            read_at = time.time()
            state = self.runtime.state()
            self.state = state
            while self._estop_presses:
                self._estop_presses.popleft()
                self.scene.show_handle(None)
            self._transitions(state)
            sent_before = self.scene.updates
            with self.server.atomic():
                self._pose_arms(state)
                self.compare.pose(self._recording_time(state))
                self.push_pad.update(state)
                for name, (position, quat) in state.objects.items():
                    self.scene.set_body_pose(name, position, quat)
                # The state's wall-clock stamp lets a page on this machine measure how late it
                # shows a state (the benchmark); it changes with the poses, in the same batch.
                self.clock.content = clock_html(state)
                if slow:
                    self._slow(state)
                if status:
                    shown = None
                    if self.loaded is not None:
                        shown = (self.loaded.name, self._recording_time(state), self.loaded.duration)
                    saving = None if self._saving is None else time.monotonic() - self._saving.since
                    take = self._take_seconds(state)
                    self.status.content = head_markdown(state, shown, saving=saving, take=take)
                    self.loop_status.content = loop_markdown(
                        state, self.arbiter.holder, len(self.arbiter.clients)
                    )
            if slow:
                # After the batch: reading a camera frame (milliseconds) never delays the poses.
                self.cameras.update(self._recording_time(state), state.mode.runs_motion)
            if self.scene.updates > sent_before:
                self.frames += 1
        if self._frame_listeners:
            timing = FrameTiming(read_at, state.wall_time, time.perf_counter() - started)
            for listener in list(self._frame_listeners):
                listener(timing)

    def on_frame(self, listener: Callable[[FrameTiming], None]) -> Callable[[], None]:
        """Call ``listener`` with each frame's :class:`FrameTiming` (on the update thread, after
        the frame's batch went out); returns the function that removes it again."""
        self._frame_listeners.append(listener)
        return lambda: self._frame_listeners.remove(listener)

    def _take_seconds(self, state: StateSnapshot) -> float | None:
        """Seconds of the Record take so far (not the wait for the leader to be held); None
        outside a running take."""
        if state.mode != Mode.RECORD or state.phase != Phase.RUN or self._take_t0 is None:
            return None
        return max(0.0, state.mode_time - self._take_t0)

    def _recording_time(self, state: StateSnapshot) -> float:
        if state.mode.replays:  # the timeline follows the recording, in the recording's own time
            return state.recording_time * state.speed  # the runtime counts played (wall) seconds
        return self.scrub_time

    def _pose_arms(self, state: StateSnapshot) -> None:
        units = state.units
        unit = self.scene.handle_unit
        if unit is not None and not self.holding and unit in units:
            self.scene.follow_hand(units[unit].angle)
        if "follower" in units:
            self.scene.set_arm("follower", units["follower"].angle)
        if "editor" in units:
            self.scene.set_arm("editor", units["editor"].angle)
        if state.mode != Mode.IDLE and "leader" in units:
            self.scene.set_arm("leader", units["leader"].angle)
        elif self.loaded is not None:
            self.scene.set_arm("leader", self.loaded.angle[self.loaded.index(self.scrub_time)])
        elif "leader" in units:
            self.scene.set_arm("leader", units["leader"].angle)

    def _slow(self, state: StateSnapshot) -> None:
        t = self._recording_time(state)
        running = state.mode.runs_motion
        if running:
            # the leader's live values are plotted only while it is recorded (else the recording is)
            shown = [u for u in state.units if u != "leader" or state.mode == Mode.RECORD]
            angles = {u: state.units[u].angle for u in shown}
            torques = {u: state.units[u].reaction_torque for u in shown}
            if state.mode == Mode.RECORD:  # the take's own time; nothing before it began
                take = self._take_seconds(state)
                if take is not None:
                    self.plots.add_live(take, angles, torques)
            else:
                self.plots.add_live(t, angles, torques)
        if state.mode.replays and self.loaded is not None:
            self.controls.set_timeline(self.loaded.duration, t)
        self.plots.set_cursor(None if state.mode == Mode.RECORD else t)
        self._slow_count += 1
        if self._slow_count % self.plot_every == 0 or not running:
            self.plots.refresh()  # sends only when something changed
            self.compare.set_cursor(None if state.mode == Mode.RECORD else t)
        self._render_bars(state, t)
        self._draw_forces(state, t)

    def _draw_forces(self, state: StateSnapshot, t: float) -> None:
        """The hand's force of each arm as an arrow at its hand (the bars' torques, in 3D)."""
        units = state.units
        live = {u: (units[u].angle, units[u].reaction_torque) for u in ("follower", "editor") if u in units}
        if state.mode != Mode.RETOUCH:
            live["editor"] = None
        if state.mode != Mode.IDLE and "leader" in units:
            live["leader"] = (units["leader"].angle, units["leader"].reaction_torque)
        elif self.loaded is not None:
            k = self.loaded.index(t)
            live["leader"] = (self.loaded.angle[k], self.loaded.torque[k])
        self.force_arrows.update(live)

    def _render_bars(self, state: StateSnapshot, t: float) -> None:
        torques: dict[str, np.ndarray | None] = {
            u: (state.units[u].reaction_torque if u in state.units else None) for u in ("follower", "editor")
        }
        ahead = None
        if state.mode != Mode.IDLE and "leader" in state.units:
            torques["leader"] = state.units["leader"].reaction_torque
        elif self.loaded is not None:
            torques["leader"] = self.loaded.torque[self.loaded.index(t)]
        else:
            torques["leader"] = None
        if self.loaded is not None and state.mode != Mode.RECORD:
            horizon = PREVIEW_SECONDS * state.speed  # 0.5 s of wall time, in recording time
            ahead = bars.preview(self.loaded.time, self.loaded.torque, t, horizon)
        # Record's bars show a new take: the selected recording's scale is not theirs
        recorded = self.loaded.torque if self.loaded is not None and state.mode != Mode.RECORD else None
        scale = bars.joint_scales(recorded, self.config.n_joints)
        self.bars.content = bars.bars_html(self.config.joint_names, scale, torques, ahead, PREVIEW_SECONDS)

    def _render_idle(self) -> None:
        """Draw everything once from the current state (before the update thread runs)."""
        self.frame()

    # --------------------------------------------------------------------- transitions
    def _new_events(self, state: StateSnapshot) -> tuple[LoopEvent, ...]:
        """The loop's events in ``state`` this console has not acted on yet (then marked seen)."""
        new = tuple(e for e in state.events if e.number > self._seen_event)
        if new:
            if new[0].number > self._seen_event + 1:  # the state keeps the newest only
                log.warning("missed %d of the loop's events", new[0].number - self._seen_event - 1)
            self._seen_event = new[-1].number
        return new

    def _transitions(self, state: StateSnapshot) -> None:
        events = self._new_events(state)
        # A take was being written: a safe stop now is followed by the save of the take so far.
        had_take = self._last_mode in (Mode.RECORD, Mode.RETOUCH) and self._last_phase == Phase.RUN
        if state.mode == Mode.RECORD and state.phase == Phase.RUN and self._last_phase != Phase.RUN:
            self._take_t0 = state.mode_time  # the leader is held: the take begins now
        if state.mode != self._last_mode:
            log.debug("mode %s -> %s", self._last_mode, state.mode)
            if self._last_mode.replays and state.mode == Mode.IDLE and self.loaded is not None:
                # the timeline stays where the motion ended, for every view alike
                ended = float(np.clip(self._recording_time(self.state), 0.0, self.loaded.duration))
                self._put_instant(ended)
            if state.mode.runs_motion:
                self.plots.clear_live()
            if state.mode == Mode.RECORD:  # a new take: the selected recording is not drawn with it
                self._take_t0 = None
                self.plots.set_recording(None, None, None)
            elif self._last_mode == Mode.RECORD and self.loaded is not None:
                self.plots.set_recording(self.loaded.time, self.loaded.angle, self.loaded.torque)
            self._release_hands()
            unit = state.mode.hand_unit
            if unit is not None:  # a new mode drives a hand: every drag begins anew
                self._drags.clear()
            self.scene.show_handle(unit, state.units[unit].angle if unit in state.units else None)
            self._last_mode = state.mode
        self._last_phase = state.phase
        self._safety_change(state, had_take, events)  # first: a safe stop's take is told with it
        if (
            first(events, EventKind.SAVING) is not None
            and state.safety.state == "ok"  # a safe stop's take is told with the safe stop
            and state.last_saved == self._last_saved
            and self._saving is None
        ):
            # a take that ended by itself (the recording's end): the page says it is being saved
            self._saving = PendingSave(self._last_saved, time.monotonic())
        if state.last_saved and state.last_saved != self._last_saved and state.mode == Mode.IDLE:
            # a take was saved: Save's (it answered "saving…"), or one that ended by itself
            self._saving = None
            try:
                self._open_saved(state.last_saved)
                level, line = self._take_ended(state.last_saved)
                self.last_save_line, self._last_save_ok = line, True
                self._announce(level, line)
            except RetouchError as exc:
                self._announce("error", str(exc))
        lost = first(events, EventKind.TAKE_NOT_SAVED)
        if lost is not None:
            self._saving = None  # told once, below, as any loop error
            self.last_save_line, self._last_save_ok = lost.text, False
            if self._stop_pending is not None:  # the safe stop's take will not open: say the stop now
                line, self._stop_pending = self._stop_pending[0], None
                self._announce("stop", line)
        if self._stop_pending is not None and time.monotonic() > self._stop_pending[1]:
            line, self._stop_pending = self._stop_pending[0], None
            self._announce("stop", f"{line}; the take so far is not saved yet (it opens here once it is)")
        told = False
        for event in events:
            if loop_error(event):
                self._announce("error", event.text)
                told = True
        if state.message and state.message != self._last_message and not told:
            # saves and safe stops are reported by the console itself, once: the loop's line is logged
            quiet = any(e.kind in QUIET for e in events)
            (log.debug if quiet else log.info)("runtime: %s", state.message)
        self._last_message = state.message

    def _safety_change(self, state: StateSnapshot, had_take: bool, events: tuple[LoopEvent, ...]) -> None:
        """Tell a new safe stop; if it cut a take short, hold the line until that take is saved
        (:meth:`_take_ended` says both), at most :data:`STOP_SAVE_WAIT`."""
        safety = (state.safety.state, state.safety.reason)
        if safety == self._last_safety:
            return
        if state.safety.state != "ok" and self._last_safety[0] == "ok":
            self.scene.show_handle(None)
            line = f"safe stop: {state.safety.reason}"
            # a take the safe stop discarded (a segment edit cut short) is saved by nobody
            if had_take and first(events, EventKind.TAKE_DISCARDED) is None:
                self._stop_pending = (line, time.monotonic() + STOP_SAVE_WAIT)
            else:
                self._announce("stop", line)
        self._last_safety = safety

    def _take_ended(self, name: str) -> tuple[str, str]:
        """(level, message) for a take that ended by itself and was saved as ``name`` (selected)."""
        pending, self._stop_pending = self._stop_pending, None
        if pending is None or self.loaded is None:
            return "info", self._saved_line(name)
        take = self.loaded  # _open_saved selected it
        marked = ", marked incomplete" if take.meta.incomplete else ""
        return "stop", f"{pending[0]}; the take so far ({take.duration:.2f} s) is saved as '{name}'{marked}"

    # ------------------------------------------------------------------------ actions
    def act(
        self,
        action: str,
        client: int | None,
        fn: Callable[[], str],
        *,
        anyone: bool = False,
        told: dict[int | None, str] | None = None,
    ) -> Outcome:
        """Run one operator action; a refusal or error becomes a message, never an exception.

        told: the refusal last told to each client in a gesture that repeats the action (a drag's
        pointer moves): the same refusal again (whatever its numbers) is returned but not told.
        """
        try:
            if not anyone:
                self.arbiter.check(client, action)
            with self._lock:
                # Decide on the latest state, not the last frame's (a loaded update thread lags).
                self.state = self.runtime.state()
                message = fn()
        except RetouchError as exc:
            text = f"{action}: {exc}" if not str(exc).startswith(action) else str(exc)
            kind = _NUMBERS.sub("#", text)  # "1.23 m beyond reach" and "1.31 m ..." are one refusal
            if told is None or told.get(client) != kind:
                self._tell(client, "error", text)
            if told is not None:
                told[client] = kind
            return Outcome(False, str(exc))
        except Exception as exc:  # a bug must not take the console down
            log.exception("%s failed", action)
            self._tell(client, "error", f"{action} failed: {exc}")
            return Outcome(False, str(exc))
        if message:
            self._tell(client, "info", message)
        return Outcome(True, message)

    def refuse(self, client: int | None, action: str, message: str) -> Outcome:
        """Refuse a page's request that names nothing the console knows (told to that client)."""

        def run() -> str:
            raise RefusedError(message)

        return self.act(action, client, run, anyone=True)

    def send(self, command: Command, **kwargs) -> Reply | None:
        return self.runtime.send(command, **kwargs)

    def select(self, name: str, client: int | None = None) -> Outcome:
        """Load recording ``name``: the ghost, plots and timeline show it; Play/ReTouch use it."""

        def run() -> str:
            if self.state.mode != Mode.IDLE:
                raise RefusedError(f"cannot change the recording while {self.state.mode} runs; Stop first")
            if client is not None:
                checks.choice(name, self.recording_names, "recording")
            recording = self.store.load(name)  # the one read of the file: the loop gets this one
            self._select_in_loop(name, recording)
            self._show_recording(name, recording)
            return ""

        return self.act("select", client, run)

    def lead_with_policy(self, name: str) -> None:
        """The loop took policy ``name`` as the leader (the Policies panel sent it): no recording
        is selected while it leads."""
        self.leading_policy, self.loaded = name, None

    def _select_in_loop(self, name: str, recording) -> None:
        """Hand ``recording`` (loaded here, as ``name``) to the loop, which reads no file; during a
        safe stop it takes none (it refuses every selection), so :meth:`reset_safety` hands over
        the one shown then."""
        if self.state.safety.state == "ok":
            self.runtime.use_recording(recording, name)

    def _show_recording(self, name: str, recording) -> None:
        self.leading_policy = None  # a recording leads again
        command = recording.command
        self.loaded = Loaded(
            name=name,
            time=np.asarray(recording.time, dtype=float),
            angle=np.asarray(command.angle, dtype=float),
            torque=np.asarray(command.torque, dtype=float),
            meta=recording.meta,
            duration=float(recording.duration),
            recording=recording,
        )
        self.scrub_time = 0.0
        self.plots.set_recording(self.loaded.time, self.loaded.angle, self.loaded.torque)
        self.plots.clear_live()
        self.controls.set_recordings(self.recording_names, name)
        self.controls.set_timeline(self.loaded.duration, 0.0)
        self.controls.info.content = self._meta_markdown(name, recording)
        self.segment.show_recording(recording)
        self.controls.mark_edited(self.loaded.duration, edited_ranges(recording.time, recording.edited))
        self.library.show_selected(name, recording.meta)
        self.compare.show_selected(name, recording, self.recording_names)
        self.cameras.show_recording(name, float(self.loaded.time[0]))
        self.scene.set_arm("leader", self.loaded.angle[0])
        self._render_bars(self.state, 0.0)
        self.plots.set_cursor(0.0)
        self.plots.refresh()

    @staticmethod
    def _meta_markdown(name: str, recording) -> str:
        m = recording.meta
        text = as_markdown_text  # the file's words show as text, never as markup
        alpha = "" if m.alpha is None else f" · α {m.alpha:g}"
        outcome = "" if not m.outcome else f" · outcome {text(m.outcome)}"
        return (
            f"**{text(name)}**: {recording.duration:.2f} s at {recording.rate:g} Hz · ×{m.speed_factor:g}"
            f" · {text(origin_label(m))}{alpha}  \nparent {text(m.parent or '–')} · {text(m.backend)}"
            f" · {text(m.created)}{outcome}"
        )

    def refresh_recordings(self, client: int | None = None) -> Outcome:
        """Re-read the store's listing (metadata only) into the list and its table."""

        def run() -> str:
            infos = self.store.list()
            self.recording_names = [i.name for i in infos]
            bad = [i for i in infos if i.meta is None]
            count = f"{len(infos)} recording{'' if len(infos) == 1 else 's'}"
            summary = f"{count} · the *Library* tab lists, labels and sorts them"
            if bad:
                text = as_markdown_text  # a file's name and why it cannot be read: text, not markup
                summary += "  \n" + "  \n".join(
                    f"**{text(i.name)}**: unreadable ({text(i.error)})" for i in bad[:5]
                )
            self.controls.listing.content = summary if infos else "*no recordings yet*"
            self.library.set_infos(infos)
            self.controls.set_recordings(self.recording_names, self.loaded.name if self.loaded else None)
            self.compare.set_names(self.recording_names)
            self.policies.refresh()
            return ""

        return self.act("refresh", client, run, anyone=True)

    recording_names: list[str] = []

    def latest_name(self) -> str:
        """The most recently created recording's name (the one a first run shows)."""
        infos = [i for i in self.store.list() if i.meta is not None]
        if not infos:
            return self.recording_names[0]
        return max(infos, key=lambda i: i.meta.created).name

    def scrub(self, t: float, client: int | None = None) -> Outcome:
        """Pose the ghost at time ``t`` [s] of the selected recording (only when no motion runs)."""

        def run() -> str:
            if self.state.mode != Mode.IDLE:
                raise RefusedError(f"scrubbing is available when no motion runs ({self.state.mode} runs)")
            if self.loaded is None:
                raise RefusedError("select a recording first")
            value = checks.number(t, "time", -math.inf, math.inf)
            self._put_instant(float(np.clip(value, 0.0, self.loaded.duration)))
            return ""

        return self.act("scrub", client, run)

    def _put_instant(self, t: float) -> None:
        """The selected recording's instant is ``t`` [s] (when idle): the one value the timeline
        and its box, the status, the ghost, the plots' cursor and the bars all show."""
        self.scrub_time = t
        if self.loaded is None:
            return
        # the slider's own move already shows t on its page; J / L, a clip or a motion's end do not
        if self.controls.timeline.value != t or self.controls.timeline.max != max(self.loaded.duration, 0.01):
            self.controls.set_timeline(self.loaded.duration, t)
        self.scene.set_arm("leader", self.loaded.angle[self.loaded.index(t)])
        self.plots.set_cursor(t)
        self.plots.refresh()
        self._render_bars(self.state, t)
        self._draw_forces(self.state, t)

    def _start(self, mode: Mode, before: Callable[[], None] | None = None) -> str:
        if mode.replays and self.loaded is None and self.leading_policy is None:
            raise RefusedError(f"{mode}: select a recording (or a policy) first")
        if self.state.mode not in (Mode.IDLE, Mode.HOME):
            raise RefusedError(f"cannot start {mode} while {self.state.mode} runs; Stop first")
        if before is not None:
            before()
        reply = self.runtime.send(SetMode(mode))
        self.state = self.runtime.state()
        self._transitions(self.state)
        # Record waits for the leader to be held: say so (the take has not started yet).
        waits = reply is not None and first(reply.events, EventKind.WAITING) is not None
        return reply.message if waits else ""

    def record(self, client: int | None = None) -> Outcome:
        """Start four-channel bilateral recording (drag the leader's handle; Stop/Save keeps the take)."""
        return self.act("record", client, lambda: self._start(Mode.RECORD))

    def play(self, client: int | None = None) -> Outcome:
        """Motion-copy the selected recording at the speed factor (after easing into its first pose)."""
        return self.act(
            "play",
            client,
            lambda: self._start(Mode.PLAY, lambda: self.send(SetSpeed(self.speed_factor))),
        )

    def retouch(self, client: int | None = None) -> Outcome:
        """Start Motion ReTouch of the selected recording at the current α and speed factor; with
        "Edit a segment only", ReTouch that segment at its edit speed and splice it back."""

        def before() -> None:
            segment = self.segment.command()
            self.send(SetSpeed(1.0 if segment.start is not None else self.speed_factor))
            self.send(SetAlpha(self.alpha_value))
            self.send(segment)  # refused (one line) when it does not fit the recording

        return self.act("retouch", client, lambda: self._start(Mode.RETOUCH, before))

    def home(self, client: int | None = None) -> Outcome:
        """Ease every simulated arm to the home pose (aligns leader and follower before Record)."""
        return self.act("home", client, lambda: self._start(Mode.HOME))

    def stop(self, client: int | None = None) -> Outcome:
        """End the running mode; a Record or ReTouch take is kept (saved) as a new recording
        (as :meth:`save`: a page's Stop answers at once, the console itself waits)."""
        return self._script_waits(self.act("stop", client, lambda: self._stop_take(client)), client)

    def save(self, client: int | None = None) -> Outcome:
        """End a Record or ReTouch take and save it as a new recording (then select it).

        A page's Save answers at once ("saving…", the status counting); the update thread tells
        "saved 'NAME'" and opens it when the runtime's state names it. The console itself
        (``client`` None: scripts, tests) waits for that, without holding the console's lock."""

        def run() -> str:
            if self._saving is not None:
                raise RefusedError(
                    f"the take is still being saved ({time.monotonic() - self._saving.since:.0f} s so far);"
                    " it opens here when it is saved"
                )
            if self.state.mode not in (Mode.RECORD, Mode.RETOUCH):
                raise RefusedError("nothing to save: Save ends a Record or ReTouch take")
            return self._stop_take(client)

        return self._script_waits(self.act("save", client, run), client)

    def _script_waits(self, outcome: Outcome, client: int | None) -> Outcome:
        """For the console itself, wait (frames, no lock held between them) until the take that
        ``outcome`` began saving is saved or failed; a page's outcome is returned as it is."""
        if client is not None or not outcome.ok or self._saving is None:
            return outcome
        deadline = time.monotonic() + SCRIPT_SAVE_WAIT
        while self._saving is not None and time.monotonic() < deadline:
            self.frame()  # takes the lock for one frame only: the page stays live meanwhile
            if self._saving is not None:
                time.sleep(0.01)
        if self._saving is not None:
            return Outcome(False, f"the take is still being saved after {SCRIPT_SAVE_WAIT:g} s")
        return Outcome(self._last_save_ok, self.last_save_line or "")

    def _stop_take(self, client: int | None = None) -> str:
        """Stop; a take the runtime saved at once is selected, one its recorder still writes is
        pending (:attr:`_saving`: the status says "saving…", a frame opens it when saved).

        A take the loop could not save (TAKE_NOT_SAVED, e.g. its journal on a full disk) is told
        once, to everyone (by ``_transitions``, as any loop error), and a Stop that found the take
        already ended so says."""
        before = self.runtime.state().last_saved
        reply = self.runtime.send(Stop())
        message = reply.message if reply is not None else ""
        caused = reply.events if reply is not None else ()
        self.state = self.runtime.state()
        # Stop ended no mode (no phase changed) and none runs: the take had just ended by itself;
        # its save is under way, done, or failed, as the loop's newest event says
        ended = first(caused, EventKind.PHASE) is None and self.state.mode == Mode.IDLE
        if ended:
            message = self.state.message or ""
            newest = self.state.events[-1] if self.state.events else None
            caused = (newest,) if newest is not None and newest.kind in TAKE_OUTCOMES else ()
        saved_event, failure = first(caused, EventKind.TAKE_SAVED), first(caused, EventKind.TAKE_NOT_SAVED)
        saved = saved_event.name if saved_event is not None else None
        failed = failure is not None
        saving = first(caused, EventKind.SAVING) is not None
        if saved is None and not failed and (saving or self._saving is not None):
            if self.state.last_saved and self.state.last_saved != before:
                saved = self.state.last_saved  # written meanwhile
            else:
                if self._saving is None:
                    self._saving = PendingSave(before, time.monotonic())
                self._transitions(self.state)
                # a page is told at once; the console itself waits and is told the save, once
                return SAVING_LINE if client is not None else ""
        if saved is None:
            told = failed and failure.number <= self._seen_event  # by an earlier frame
            self._transitions(self.state)
            if failed and ended and told:
                raise RefusedError(f"nothing to stop; {failure.text}")
            return "" if failed else message
        self._saving = None
        self._open_saved(saved)
        self._transitions(self.state)
        self.last_save_line, self._last_save_ok = self._saved_line(saved), True
        return self.last_save_line

    def _saved_line(self, name: str) -> str:
        """The one message of a save: what was saved, how it was made and from what."""
        meta = self.loaded.meta if self.loaded is not None and self.loaded.name == name else None
        if meta is None:
            return f"saved '{name}'"
        source = f" from '{meta.parent}'" if meta.parent else ""
        cut = f", cut short: {meta.outcome}" if meta.incomplete and meta.outcome else ""
        return f"saved '{name}' ({origin_label(meta)}{source}{cut})"

    def _open_saved(self, name: str) -> None:
        """A take was saved: list it and select it (the ghost and plots show it)."""
        self._last_saved = name
        self.refresh_recordings(None)
        recording = self.store.load(name)
        self._select_in_loop(name, recording)
        self._show_recording(name, recording)

    def speed_up(self, client: int | None = None) -> Outcome:
        """Save the selected recording sped up ×k (the speed factor) as a new one and select it."""

        def run() -> str:
            if self.loaded is None:
                raise RefusedError("select a recording first")
            k = self.speed_factor
            if k == 1.0:
                raise RefusedError("the speed factor is 1: set it above 1 first")
            name = self.store.speed_up(self.loaded.name, k)
            self.refresh_recordings(None)
            recording = self.store.load(name)
            self.runtime.use_recording(recording, name)
            self._show_recording(name, recording)
            self.controls.speed.value = self.speed_factor = 1.0  # the new recording is already ×k
            self.send(SetSpeed(1.0))
            return f"saved '{name}' (×{k:g} of '{recording.meta.parent}')"

        return self.act("speed up", client, run)

    def set_alpha(self, alpha: float, client: int | None = None) -> Outcome:
        """Set ReTouch's α (0..1), live within one tick when ReTouch runs."""

        def run() -> str:
            value = checks.number(alpha, "α", *checks.ALPHA_RANGE)
            self.send(SetAlpha(value))
            self.alpha_value = value
            if client is None:
                self.controls.alpha.value = value
            return ""

        outcome = self.act("α", client, run)
        if not outcome.ok:  # every page shows the α in force again
            self.controls.alpha.value = self.alpha_value
        return outcome

    def set_speed(self, speed: float, client: int | None = None) -> Outcome:
        """Set the speed factor k (> 0; below 1 slows down) for the next Play or ReTouch."""

        def run() -> str:
            value = checks.number(speed, "speed factor", *checks.SPEED_RANGE)
            self.send(SetSpeed(value))
            self.speed_factor = value
            if client is None:
                self.controls.speed.value = value
            return ""

        outcome = self.act("speed", client, run)
        if not outcome.ok:  # every page shows the factor in force again
            self.controls.speed.value = self.speed_factor
        return outcome

    def _release_hands(self) -> None:
        """Let go of both virtual hands (no stale target pulls an arm when a mode starts)."""
        self.gripper = None
        self.holding = False
        self._hand_target = None
        for unit in (Mode.RECORD.hand_unit, Mode.RETOUCH.hand_unit):
            if self.state.hand_targets.get(unit) is not None:
                self.send(SetHandTarget(unit, None), wait=False)

    def send_target(self, unit: str, position: np.ndarray, wxyz: np.ndarray) -> None:
        """Send the virtual hand's target: ``position`` [m], ``wxyz`` in the arm's base frame."""
        self._read_bases(self.state)
        base_pos, base_quat = self._unit_base.get(unit, (np.zeros(3), np.array([1.0, 0, 0, 0])))
        world_pos, world_quat = compose(base_pos, base_quat, position, wxyz)
        # The mode it is meant for: the loop ignores it if that mode has ended when it arrives.
        command = SetHandTarget(unit, tuple(world_pos), tuple(world_quat), self.gripper, mode=self.state.mode)
        self.send(command, wait=False)

    def _read_bases(self, state: StateSnapshot) -> None:
        base = self.config.base_link
        if base not in state.link_names:
            return
        k = state.link_names.index(base)
        for unit, (positions, quats) in state.link_poses.items():
            self._unit_base[unit] = (np.array(positions[k]), np.array(quats[k]))

    def move_hand(
        self, position: np.ndarray, wxyz: np.ndarray, client: int | None = None, phase: str | None = None
    ) -> Outcome:
        """The drag handle moved to ``position`` [m], ``wxyz`` (arm base frame): drive the virtual hand.

        phase: the drag's "start", "update" or "end" (viser's), or None for a programmatic move
        (scripts, tests), which holds until :meth:`let_go` or the mode's end. The hand holds the
        target while the drag lasts; at its end it lets go, as an operator's hand leaves the arm.
        A drag still held when its mode ends drives nothing more (``drags.py``): its next event
        says so once, calmly, and the handle goes back to the arm's hand. A refusal of a drag's
        move (out of reach, another browser holds control) is told once per drag, not per move.
        """

        def run() -> str:
            unit = self.state.mode.hand_unit
            if phase is None:
                action = DRIVE
            else:
                drag, action = drag_step(self._drags.get(client), phase, self.state.mode)
                if drag is not None:
                    self._drags[client] = drag
            if action == IGNORE:
                return ""
            if action in (TELL, BACK):
                self._handle_back(drag.unit)
                return ignored_line(drag) if action == TELL else ""
            if unit is None:
                raise RefusedError("the hand handle drives the leader in Record or the editor in ReTouch")
            if action == RELEASE:
                self.send(SetHandTarget(unit, None), wait=False)
                self.holding = False
                return ""
            target, rotation = checks.hand_pose(position, wxyz, self.max_hand_distance)
            self._hand_target = (target, rotation)
            self.holding = True
            if client is None:
                self.scene.handle.position = target
                self.scene.handle.wxyz = rotation
            self.send_target(unit, target, rotation)
            return ""

        if phase is None:
            return self.act("hand", client, run)
        if phase == "start":  # a new drag: its refusals are told again, once each
            self._drag_refusals.pop(client, None)
        outcome = self.act("hand", client, run, told=self._drag_refusals)
        if phase == "end":
            self._drag_refusals.pop(client, None)
        return outcome

    def _handle_back(self, unit: str | None) -> None:
        """Put the handle back at ``unit``'s hand, where the arm is (a drag moved it away)."""
        if unit is not None and unit in self.state.units:
            self.scene.follow_hand(self.state.units[unit].angle)

    def let_go(self, client: int | None = None) -> Outcome:
        """Release the virtual hand (the arm is left to the controller)."""

        def run() -> str:
            self._release_hands()
            return ""

        return self.act("let go", client, run)

    def set_gripper(self, closed: bool, client: int | None = None) -> Outcome:
        """Close (True) or open the gripper of the hand the handle drives (taking hold of it there)."""

        def run() -> str:
            unit = self.state.mode.hand_unit
            if unit is None:
                raise RefusedError("the gripper control drives the leader in Record or the editor in ReTouch")
            # Where the holder's last drag put the hand, else where the arm's hand is: never the
            # handle's own pose, which any page may have moved.
            if self.holding and self._hand_target is not None:
                position, wxyz = self._hand_target
            elif unit in self.state.units:
                position, wxyz = self.scene.kin.hand_pose(self.state.units[unit].angle)
            else:
                raise RefusedError(f"the {unit} is not running")
            self.gripper = 1.0 if bool(closed) else 0.0
            self.holding = True
            self._hand_target = (np.asarray(position, dtype=float), np.asarray(wxyz, dtype=float))
            self.send_target(unit, *self._hand_target)
            return ""

        return self.act("gripper", client, run)

    def emergency_stop(self, client: int | None = None) -> Outcome:
        """Safe stop now (damping, then torque off), from any client, in any mode.

        The one action that waits for nothing: no lock of the console, no command queue, no
        page work (the runtime's e-stop line; the next frame hides the handle).
        """
        who = "the console" if client is None or client < 0 else f"client {client}"
        if not self.runtime.emergency_stop(f"emergency stop by {who}"):
            log.error("emergency stop by %s: the control loop is not running", who)
            return Outcome(False, "the control loop is not running")
        self._estop_presses.append(client)
        return Outcome(True, "")

    def _press_estop(self, client: int) -> None:
        """A page's press of the e-stop (its button or its key), on the web server's receiving thread."""
        self.emergency_stop(client)

    def reset_safety(self, client: int | None = None) -> Outcome:
        """Clear a finished safe stop: the arms hold their poses, idle; the reply names the next
        step (Home, which brings them up at a fraction of the velocity limit)."""

        def run() -> str:
            if self.state.safety.state == "ok":
                return "safety is ok: nothing to reset"
            reply = self.send(ResetSafety())
            loaded = self.loaded
            if loaded is not None and self.runtime.state().recording != loaded.name:
                self.runtime.use_recording(loaded.recording, loaded.name)  # shown during the safe stop
            if reply is not None and first(reply.events, EventKind.SAFETY_RESET) is None:
                return reply.message  # nothing was reset (safety was ok by then)
            return RESET_NEXT

        return self.act("reset safety", client, run)

    def set_visible(self, unit: str, visible: bool) -> None:
        """Show or hide one arm (a view setting: anyone may change it)."""
        self.scene.set_visible(unit, bool(visible))

    def set_compare(self, name: str, client: int | None = None) -> Outcome:
        """Compare the selected recording with recording ``name`` (``"(none)"``: no comparison):
        a green ghost, its traces in the plots and the difference lane (a view setting)."""

        def run() -> str:
            self.compare.choose(name, self.recording_names)
            return ""

        outcome = self.act("compare", client, run, anyone=True)
        if not outcome.ok:  # every page shows the comparison in force again
            self.compare.set_names(self.recording_names)
        return outcome

    def set_plot_joint(self, joint: int) -> None:
        """Plot joint ``joint`` (0-based; a view setting); the *Plot joint* list shows it."""
        option = self.controls.joint.options[joint]
        if self.controls.joint.value != option:  # a script's choice: the list follows it
            self.controls.joint.value = option
        self.plots.set_joint(joint)
        self.plots.refresh()

    def take_control(self, client: int) -> Outcome:
        """Give control to ``client``; the others watch."""

        def run() -> str:
            before = self.arbiter.holder
            self.arbiter.take(client)
            self._update_client_widgets()
            log.info("client %s took control", client)
            if before is not None and before != client:  # the holder is told, never left guessing
                line = f"client {client} took control: you watch now (press 'Take control' to take it back)"
                self._tell(before, "control", line)
            return ""

        return self.act("take control", client, run, anyone=True)

    # ------------------------------------------------------------------------- clients
    def _on_connect(self, client: viser.ClientHandle) -> None:
        self.arbiter.connect(client.client_id)
        with self._folder_lock, self.controls.control_folder:
            who = client.gui.add_markdown("")
            take = client.gui.add_button("Take control", icon=viser.Icon.HAND_GRAB)
        take.on_click(lambda e: self.take_control(client.client_id))
        self._client_widgets[client.client_id] = (client, who, take)
        self._update_client_widgets()
        log.info("client %s connected (%d connected)", client.client_id, len(self.arbiter.clients))

    def _on_disconnect(self, client: viser.ClientHandle) -> None:
        self.arbiter.disconnect(client.client_id)
        with self._lock:
            self._drags.pop(client.client_id, None)
            self._drag_refusals.pop(client.client_id, None)
        self._client_widgets.pop(client.client_id, None)
        self._update_client_widgets()
        log.info("client %s disconnected", client.client_id)

    def _update_client_widgets(self) -> None:
        for cid, (_, who, take) in list(self._client_widgets.items()):
            try:
                who.content = self.arbiter.describe(cid)
                take.visible = cid != self.arbiter.holder
            except RuntimeError:  # the client left meanwhile: viser removed its widgets
                self._client_widgets.pop(cid, None)

    # --------------------------------------------------------------------- messages
    def _tell(self, client: int | None, level: str, message: str) -> None:
        """Show ``message`` to one client (or log only, for the console itself)."""
        self.events.add(level, message)
        (log.info if level == "info" else log.warning)("%s", message)
        if client is None:
            return
        handle = self.server.get_clients().get(client)
        if handle is not None:
            self._notify(handle, level, message)

    def _announce(self, level: str, message: str) -> None:
        """Show ``message`` to every client."""
        self.events.add(level, message)
        (log.info if level == "info" else log.warning)("%s", message)
        for handle in self.server.get_clients().values():
            self._notify(handle, level, message)

    @staticmethod
    def _notify(handle: viser.ClientHandle, level: str, message: str) -> None:
        titles = {"error": "Refused or failed", "stop": "Safe stop", "control": "Control taken"}
        title = titles.get(level, "Console")
        color = "blue" if level == "info" else "red"
        # The page shows a notification as text; a message quoting a file is clamped to one line.
        body = plain_text(message, MAX_MESSAGE)
        handle.add_notification(title, body, color=color, auto_close_seconds=8.0 if level == "info" else 15.0)

    # ---------------------------------------------------------------------------- world
    def _draw_world(self, scene: SceneBuilder) -> None:
        """Draw the follower's task scene (desk, racks, tube) from its MjSpec builder."""
        model = scene(self.config).compile()
        data = mujoco.MjData(model)
        mujoco.mj_forward(model, data)
        link_names = {link.name for link in self.config.links}
        skip = {b for b in range(model.nbody) if model.body(b).name in link_names}
        self.scene.add_world(model, data, skip)
