"""The engine: plants, controllers, the safety monitor and the modes, one tick at a time.

No clock and no process here: :meth:`Engine.tick` advances exactly one control period, so the
same engine runs paced in the loop's process (:mod:`.worker`) and as fast as possible in
headless commands and tests. Commands (:mod:`.commands`) are applied between ticks by
:meth:`Engine.handle`, which either does the whole thing or refuses with a one-line reason.
What happens (a take saved, a mode's phase, a safe stop) is published as numbered, typed events
(:mod:`.events`, :attr:`Engine.log`) besides the message for people; only when it happens.

Every simulated unit is driven at every tick: by the mode's controller when it takes part
(bilateral: leader and follower; motion copying: follower; ReTouch: follower and editor), else by
a unilateral tracker that holds its pose or eases it along a path (into a recording's first pose,
or home).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from retouch_console.backend.control import ControlParams
from retouch_console.backend.control.types import UnitReading, checked_alpha
from retouch_console.backend.edits.time_warp import check_factor
from retouch_console.backend.learn.policy_folder import runner_of
from retouch_console.backend.learn.policy_leader import LeadingPolicy, PolicyLeader
from retouch_console.backend.plants.recorded import RecordedLeader, Track, track_of
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.controllers import Tracker, make_controller
from retouch_console.backend.runtime.events import EventKind, EventLog, LoopEvent
from retouch_console.backend.runtime.rig import SimRig
from retouch_console.backend.runtime.safety import OFF, OK, SafetyMonitor
from retouch_console.backend.runtime.segment_edit import (
    DISCARD,
    FALL,
    EditorKeeper,
    SegmentRun,
    keeps_editor,
)
from retouch_console.backend.runtime.state import Phase
from retouch_console.backend.runtime.tracks import open_track
from retouch_console.backend.store import Recording, RecordingMeta
from retouch_console.errors import HardwareError, RecordingError, RefusedError, RetouchError

EASE_IN, RUN = Phase.EASE_IN, Phase.RUN
#: The units each motion mode drives (the leader of play and retouch is the recording).
UNITS_NEEDED = {
    Mode.RECORD: ("leader", "follower"),
    Mode.PLAY: ("follower",),
    Mode.RETOUCH: ("follower", "editor"),
}
#: Home's first phase: the grippers open where the arms are, so nothing held is dragged along.
RELEASE = Phase.RELEASE
#: Record's first phase while nobody holds the simulated leader: both arms are held where they
#: are and no take is written; the take starts at the tick the leader's hand takes hold. A
#: bilateral pair left alone is not held by anything in its common mode (force control with a
#: zero reference): the DOB's lag on gravity is a negative damping there, and the pair falls
#: (docs/runtime.md, "Record: why a pair left alone falls").
WAIT_HAND = Phase.WAIT_HAND
#: Home plans each move so that no joint's reference exceeds this share of the velocity limit
#: ([safety] velocity_limit). Home recovers from a safe stop, with the arms wherever they fell,
#: and must never trip the limit it recovers from: a fixed-time Home from a fallen pose tripped
#: it (shoulder_pan at 4.84 rad/s, about twice its reference's peak, as the tracker caught up),
#: so the reference keeps to a quarter and even such a lag stays near half the limit.
HOME_VELOCITY_FRACTION = 0.25


class EasePath(NamedTuple):
    """A unit's unilateral reference: a minimum-jerk move start -> goal [rad] (n_joints,) each,
    begun at t0 [s] of engine time and lasting duration [s] (0: hold at goal)."""

    start: np.ndarray
    goal: np.ndarray
    t0: float
    duration: float


@dataclass
class UnitValues:
    """The latest values of one unit for the published state (n_joints,) each."""

    angle: np.ndarray
    velocity: np.ndarray
    reaction_torque: np.ndarray
    torque_ref: np.ndarray


def min_jerk_path(
    start: np.ndarray, goal: np.ndarray, duration: float, t: float
) -> tuple[np.ndarray, np.ndarray]:
    """Angle [rad] and velocity [rad/s] at time t [s] of a minimum-jerk move start -> goal."""
    if duration <= 0 or t >= duration:
        return goal.copy(), np.zeros_like(goal)
    s = max(t, 0.0) / duration
    blend = s**3 * (10 - 15 * s + 6 * s * s)
    rate = (30 * s * s - 60 * s**3 + 30 * s**4) / duration
    return start + blend * (goal - start), rate * (goal - start)


#: Peak speed of a minimum-jerk move over its mean speed (15/8, at half its duration).
MIN_JERK_PEAK = 1.875


def paced_seconds(start: np.ndarray, goal: np.ndarray, velocity_limit: float, shortest: float) -> float:
    """The duration [s] of a minimum-jerk move start -> goal [rad] whose peak joint speed stays
    within ``HOME_VELOCITY_FRACTION`` × ``velocity_limit`` [rad/s], and at least ``shortest`` [s]."""
    step = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
    distance = float(np.max(np.abs(step), initial=0.0))
    return max(float(shortest), MIN_JERK_PEAK * distance / (HOME_VELOCITY_FRACTION * float(velocity_limit)))


class _Due:
    """A tick's results that :meth:`Engine.finish_tick` makes: the mode's controller and its
    control step, the held units' (unit, controller, step) whose values are shown, and the
    take's row (writer, take time [s], scalars) once the tick was applied."""

    __slots__ = ("main", "held", "row")

    def __init__(self) -> None:
        self.main: tuple | None = None
        self.held: list[tuple] = []
        self.row: tuple | None = None


class Engine:
    """The runtime's state machine over a :class:`SimRig`.

    params: the controllers' parameters (their period is the tick); store: a
    ``RecordingStore`` for takes and for selecting recordings by name; takes: what starts a take
    (default ``store.begin_take``; the loop's process passes the recorder's, whose ``finish``
    returns None and reports the name later through :meth:`saved`); without either, record and
    ReTouch are refused. save_play: also save the follower's run of every motion copying.
    cameras: a ``CameraFeed`` (``runtime/cameras.py``): every take records the cameras, the
    engine only asks for frames (None: no cameras).
    """

    def __init__(
        self,
        rig: SimRig,
        params: ControlParams,
        store=None,
        *,
        takes=None,
        save_play: bool = False,
        cameras=None,
    ) -> None:
        self.rig = rig
        self.config = rig.config
        self.params = params
        self.period = params.period
        self.store = store
        self.begin_take = takes if takes is not None else (store.begin_take if store is not None else None)
        self.save_play = save_play
        self.safety = SafetyMonitor(self.config, self.period)
        self.n = self.config.n_joints
        self.mode, self.phase = Mode.IDLE, Phase.NONE
        #: what happened, numbered (published with the state; a command's reply carries its own)
        self.log = EventLog()
        self.time = 0.0
        self.ticks = 0
        self.mode_start = 0.0
        self.alpha = float(params.alpha)
        self.speed = 1.0
        self.recording: Track | None = None  # what Play and ReTouch replay (checked where made)
        self.recording_name: str | None = None
        self.segment = None  # the Segment the next ReTouch edits (None: the whole recording)
        self.segment_lead_in = False  # play the recording from its start up to the window
        self.segment_run: SegmentRun | None = None
        self.keeper: EditorKeeper | None = None
        self.leader: RecordedLeader | PolicyLeader | None = None
        self.policy: LeadingPolicy | None = None  # a policy selected to lead (instead of a recording)
        #: a policy leader's due tick waits for its prediction (headless: no clock to keep, the
        #: same run on any machine); the loop's process sets False (late = held and counted)
        self.policy_waits = True
        self.policy_counts: tuple[int, int] | None = None
        self.controller = None
        self.writer = None
        self.take_start = 0
        #: why the take's journal cannot be written (its writer raised), until the take is ended
        self.take_failure: str | None = None
        self.message: str | None = None
        self.last_saved: str | None = None
        self.last_result = None
        self.trackers: dict[str, Tracker] = {}
        self.paths: dict[str, EasePath] = {}
        zeros = np.zeros(self.n)
        self._zeros = np.zeros(self.n)
        self._zeros.flags.writeable = False  # shared by every tick that needs zeros (never written)
        self.values: dict[str, UnitValues] = {
            u: UnitValues(arm.angle, zeros.copy(), zeros.copy(), zeros.copy()) for u, arm in rig.arms.items()
        }
        self.text_version = 0
        self.cameras = cameras
        self.camera_lines: list[str] = []  # what became of the cameras, one line each (headless prints them)
        # What the cameras draw the scene from: the simulated follower's whole state (none real).
        follower = rig.arms.get("follower")
        simulated = follower is not None and follower.simulated
        self._scene_arm = follower if simulated else None
        self._scene_qpos = follower.data.qpos if simulated else np.zeros(0)
        self._limp: set[str] = set()  # units switched off in this safe stop (switched off once)
        self._frame_due: tuple[float, float] | None = None  # (loop time, take time) [s] of a frame
        #: make each tick's results after it, in the loop's after-tick thread (False: at once)
        self.defer_results = False
        self._due: _Due | None = None  # the last tick's results, not made yet (finish_tick)
        self._hold_all()

    # ------------------------------------------------------------------ helpers

    @property
    def arms(self):
        return self.rig.arms

    def _read(self) -> dict[str, UnitReading]:
        return {u: arm.read() for u, arm in self.arms.items()}

    def say(self, message: str | None) -> None:
        """Show ``message`` as the state's message (a line for people; readers act on events)."""
        self.message = message
        self.text_version += 1

    @property
    def events(self) -> tuple[LoopEvent, ...]:
        """The newest events (increasing numbers)."""
        return self.log.events

    def event(
        self,
        kind: EventKind,
        text: str = "",
        *,
        say: bool = True,
        name: str = "",
        reason: str = "",
        mode: str = "",
    ) -> LoopEvent:
        """Publish an event of ``kind`` with the line ``text`` for people, also said as the
        state's message unless ``say`` is False (it comes with another line)."""
        event = self.log.add(kind, name=name, reason=reason, mode=mode, text=text)
        if say and text:
            self.message = text
        self.text_version += 1
        return event

    def refused(self, what: str, reason: str, text: str | None = None) -> None:
        """Tell a refusal that no reply tells (a fire-and-forget command, a mode refused in a
        tick): said, and published as a REFUSED event of ``what``. The same refusal again (a
        drag's every move) is said again but is one event."""
        text = f"refused: {reason}" if text is None else text
        last = self.log.newest
        if last is not None and last.kind == EventKind.REFUSED and (last.name, last.reason) == (what, reason):
            self.say(text)
            return
        self.event(EventKind.REFUSED, text, name=what, reason=reason)

    def not_saved(self, reason: str) -> None:
        """A take that ended could not be saved (the recorder's answer): said, and published."""
        self.event(EventKind.TAKE_NOT_SAVED, f"take not saved: {reason}", reason=reason)

    def _set_mode(self, mode: Mode, phase: Phase = Phase.NONE) -> None:
        changed = (mode, phase) != (self.mode, self.phase)
        self.mode, self.phase = mode, phase
        self.mode_start = self.time
        self.text_version += 1
        if changed:
            self.event(EventKind.PHASE, name=phase, mode=mode)

    def _set_phase(self, phase: Phase) -> None:
        """The running mode's next phase."""
        self.phase = phase
        self.event(EventKind.PHASE, name=phase, mode=self.mode)

    def _home_seconds(self, start: np.ndarray, goal: np.ndarray) -> float:
        """How long Home's move from ``start`` to ``goal`` [rad] takes: the configured ease-in,
        longer where the distance needs it (:func:`paced_seconds`)."""
        safety = self.config.safety
        return paced_seconds(start, goal, safety.velocity_limit, safety.ease_in_seconds)

    def _track(self, unit: str, reading: UnitReading, goal: np.ndarray | None, duration: float = 0.0) -> None:
        """Drive ``unit`` with a unilateral tracker: hold its pose (goal None) or move to goal."""
        tracker = self.trackers.get(unit)
        if tracker is None:
            tracker = self.trackers[unit] = Tracker(self.params, unit)
        tracker.reset(reading)
        start = np.array(reading.angle, dtype=float)
        goal = start if goal is None else np.asarray(goal, dtype=float)
        self.paths[unit] = EasePath(start, goal, self.time, duration)

    def _hold_all(self) -> None:
        readings = self._read()
        for unit in self.arms:
            self._track(unit, readings[unit], None)

    def _reference(self, unit: str) -> tuple[np.ndarray, np.ndarray]:
        path = self.paths[unit]
        if self.time - path.t0 >= path.duration:  # held (the common case): no new arrays
            return path.goal, self._zeros
        return min_jerk_path(path.start, path.goal, path.duration, self.time - path.t0)

    def _eased(self, units) -> bool:
        return all(self.time - self.paths[u].t0 >= self.paths[u].duration for u in units)

    def meta(self, controller: str, **fields):
        """Recording metadata for a take of this engine."""
        p = self.params
        params = {
            "period": p.period,
            "kp": p.kp.tolist(),
            "kd": p.kd.tolist(),
            "kf": p.kf.tolist(),
            "cutoff": p.cutoff.tolist(),
            "profile": p.model.name,
        }
        backend = "simulation" if self.rig.simulated else "hardware"
        return RecordingMeta(
            robot=self.config.name, backend=backend, controller=controller, params=params, **fields
        )

    # ------------------------------------------------------------------ commands

    def handle(self, command: c.Command) -> str:
        """Apply one command between ticks; returns a one-line confirmation, raises RefusedError."""
        self.finish_tick()
        if self.take_failure is not None:  # ended before the command: a Stop finds nothing running
            self._take_failed()
        if isinstance(command, c.EmergencyStop):
            self.trip(command.reason)
            return "emergency stop: safe stop started"
        if isinstance(command, c.ResetSafety):
            return self._reset_safety()
        if isinstance(command, c.SetHandTarget):
            return self._hand(command)
        if isinstance(command, c.SetAlpha):
            return self._alpha(command.alpha)
        if self.safety.state != OK:
            raise RefusedError(f"safe stop ({self.safety.reason}): reset safety first")
        if isinstance(command, c.SetMode):
            return self._start(command.mode)
        if isinstance(command, c.Stop):
            return self._stop_command()
        if isinstance(command, c.SetSegment):
            return self._set_segment(command)
        if isinstance(command, c.SetSpeed):
            return self._speed(command.speed)
        if isinstance(command, c.SelectRecording):
            return self.select(command.name)
        if isinstance(command, c.UseTrack):
            return self._use_track(command.spec)
        if isinstance(command, c.UsePolicy):
            runner = runner_of(command.spec, command.weights, command.name)
            return self.use_policy(LeadingPolicy(command.name, runner, command.spec, self.config))
        raise RefusedError(f"unknown command {type(command).__name__}")

    def _hand(self, command: c.SetHandTarget) -> str:
        hand = self.rig.hands.get(command.unit)
        backend = self.rig.backends.get(command.unit, "simulation")
        if hand is None and backend != "simulation":
            raise RefusedError(
                f"the {command.unit} is a real arm ({backend}): it has no virtual hand; move the arm itself"
            )
        if hand is None:
            raise RefusedError(f"no virtual hand on '{command.unit}'")
        if command.mode is not None:
            try:
                meant = Mode(command.mode)
            except ValueError:
                raise RefusedError(f"hand target for unknown mode '{command.mode}'") from None
            if meant != self.mode:
                # Sent during a mode that has ended since (a drag still held at Stop, at the
                # recording's end, at a safe stop): nothing more to drive, and nothing went wrong.
                return f"{command.unit} hand target ignored: sent for {meant}, {self.mode} now"
        if command.position is None:
            if self.mode == Mode.RECORD and self.phase == RUN and command.unit == "leader":
                # A bilateral pair left alone falls (WAIT_HAND): the hand rests on the arm instead.
                gripper = None if hand.target is None else hand.target.gripper
                hand.hold_here(gripper)
                return "leader hand rests where it is (a bilateral pair left alone falls)"
            hand.release()
            return f"{command.unit} hand released"
        try:
            hand.set_target(np.array(command.position), command.rotation, command.gripper)
        except RetouchError as exc:
            raise RefusedError(str(exc)) from None
        return f"{command.unit} hand target set"

    def _alpha(self, alpha: float) -> str:
        self.alpha = checked_alpha(alpha)
        if self.mode == Mode.RETOUCH and self.phase == RUN and self.controller is not None:
            self.controller.set_alpha(self.alpha)
        self.text_version += 1
        return f"alpha = {self.alpha:g}"

    def _speed(self, speed: float) -> str:
        if self.mode.replays:
            raise RefusedError(f"cannot change the speed during {self.mode}; stop first")
        self.speed = check_factor(speed)
        return f"speed ×{self.speed:g}"

    def select(self, name: str) -> str:
        """Select (load and check) the store's recording ``name`` for play and ReTouch."""
        if self.mode.replays:
            raise RefusedError(f"cannot select a recording during {self.mode}; stop first")
        if self.store is None:
            raise RefusedError("no recording store is open")
        recording = self.store.load(name, self.config.joint_names)
        return self.use_recording(recording, name)

    def _use_track(self, spec) -> str:
        """The console's process shared a checked track: replay its rows where they are."""
        if self.mode.replays:
            raise RefusedError(f"cannot select a recording during {self.mode}; stop first")
        return self.use_recording(open_track(spec), spec.name)

    def use_recording(self, recording: Recording | Track, name: str | None = None) -> str:
        """Select what Play and ReTouch replay: a store ``Recording`` in memory (headless
        commands, tests; its track is made and checked here) or a checked :class:`Track`."""
        track = track_of(recording, name)
        if abs(track.rate * self.period - 1.0) > 1e-6:
            raise RefusedError(
                f"recording '{name}' was taken at {track.rate:g} Hz; "
                f"the loop runs at {1 / self.period:g} Hz"
            )
        self.recording, self.recording_name, self.policy = track, name, None
        self.text_version += 1
        return f"selected '{name}' ({track.duration:.2f} s)"

    def use_policy(self, policy: LeadingPolicy) -> str:
        """Select a policy (``learn.open_policy``) to lead play and ReTouch instead of a recording."""
        if self.mode.replays:
            raise RefusedError(f"cannot select a policy during {self.mode}; stop first")
        self.recording, self.recording_name, self.policy = None, policy.name, policy
        self.text_version += 1
        return f"selected policy '{policy.name}' (leads {policy.duration:.2f} s)"

    def _follower_values(self) -> UnitValues:
        return self.values["follower"]

    def _drop_leader(self) -> None:
        leader, self.leader = self.leader, None
        if leader is None:
            return
        leader.close()
        if isinstance(leader, PolicyLeader) and leader.steps + leader.late:
            #: the last policy run's predictions: (used, late), for the headless summary and benches
            self.policy_counts = (leader.steps, leader.late)
            self.text_version += 1

    def _start(self, name: Mode | str) -> str:
        try:
            mode = Mode(name)
        except ValueError:
            raise RefusedError(f"unknown mode '{name}' (known: {', '.join(Mode)})") from None
        if mode == Mode.IDLE:
            return self.stop()
        if self.mode not in (Mode.IDLE, Mode.HOME):
            raise RefusedError(f"cannot start {mode} during {self.mode}; stop first")
        readings = self._read()
        if mode == Mode.HOME:
            # Open the hands first, then move: an arm that leaves with its fingers still round a
            # tube held in a rack pries them open, and they snap past the velocity limit.
            gripper, opened = self.config.gripper_index, self.rig.release
            for unit in self.arms:
                goal = np.array(readings[unit].angle, dtype=float)
                goal[gripper] = max(goal[gripper], opened)
                # only the gripper moves here, by at most release_gripper_deg over release_seconds
                self._track(unit, readings[unit], goal, self.config.safety.release_seconds)
            self._set_mode(Mode.HOME, RELEASE)
            return "easing home (opening the grippers first)"
        missing = [u for u in UNITS_NEEDED[mode] if u not in self.arms]
        if missing:
            raise RefusedError(f"{mode} needs the {' and '.join(missing)}, which this runtime does not have")
        if mode == Mode.RECORD:
            return self._start_record(readings)
        if self.recording is None and self.policy is None:
            raise RefusedError(f"select a recording before {mode}")
        self.segment_run = None
        if self.policy is not None:
            if self.segment is not None and mode == Mode.RETOUCH:
                raise RefusedError("a policy leads the whole run: clear the segment first")
            if self.speed != 1.0:
                raise RefusedError("a policy leads at its own pace: set the speed to ×1 first")
            leader = self.policy.leader(self._follower_values, wait=self.policy_waits)
        elif mode == Mode.RETOUCH and self.segment is not None:
            if self.speed != 1.0:
                raise RefusedError("a segment edit plays at its edit speed: set the speed to ×1 first")
            self.segment_run = SegmentRun(self.recording, self.segment, self.period, self.segment_lead_in)
            leader = self.segment_run.leader
        else:
            leader = RecordedLeader.from_track(self.recording, self.speed)
        first = leader.read().angle
        ease = self.config.safety.ease_in_seconds
        units = ("follower",) if mode == Mode.PLAY else ("follower", "editor")
        if mode == Mode.RETOUCH and self.begin_take is None:
            raise RefusedError("no recording store is open to save the ReTouch result")
        for unit in units:
            self._track(unit, readings[unit], first, ease)
        self.leader = leader
        self._set_mode(mode, EASE_IN)
        if self.segment_run is not None:
            return f"{mode} {self.segment_run.describe()}; easing into the window's first pose ({ease:g} s)"
        return f"{mode}: easing into the recording's first pose ({ease:g} s)"

    def _start_record(self, readings: Mapping[str, UnitReading]) -> str:
        if self.begin_take is None:
            raise RefusedError("no recording store is open to save the take")
        self.safety.check_start({u: readings[u].angle for u in ("leader", "follower")})
        hand = self.rig.hands.get("leader")
        if hand is not None and hand.target is None:
            self._hold_all()
            self._set_mode(Mode.RECORD, WAIT_HAND)
            text = (
                "record: the take starts when the leader is held (drag its handle); "
                "until then both arms hold still"
            )
            self.event(EventKind.WAITING, text, say=False, name="leader", mode=Mode.RECORD)
            return text
        return self._begin_record(readings)

    def _begin_record(self, readings: Mapping[str, UnitReading]) -> str:
        """Start the bilateral take now, from the units' ``readings``."""
        controller = make_controller("bilateral", self.params)
        controller.reset({u: readings[u] for u in controller.units})
        self._open_take(self.meta("bilateral"), controller.units)
        self.controller, self.take_start = controller, self.ticks
        for unit in controller.units:
            self.trackers.pop(unit, None)
        self._set_mode(Mode.RECORD, RUN)
        return "recording (bilateral)"

    def _begin_motion(self, readings: Mapping[str, UnitReading]) -> None:
        """Ease-in done: start motion copying or ReTouch from the recording's first row."""
        units = ("leader", "follower") if self.mode == Mode.PLAY else ("leader", "follower", "editor")
        present = {u: (self.leader.read() if u == "leader" else readings[u]) for u in units}
        try:
            self.safety.check_start({u: present[u].angle for u in units})
        except RefusedError as exc:
            mode = self.mode  # the one refused (idle once it is told)
            self._drop_leader()
            self._to_idle()
            self.refused(mode, str(exc), f"{mode} refused: {exc}")
            return
        if self.mode == Mode.PLAY:
            controller = make_controller("motion-copying", self.params)
        else:
            run = self.segment_run
            controller = make_controller(
                "retouch", self.params, alpha=self.alpha if run is None else run.alpha(self.alpha)
            )
        controller.reset(present)
        rec = self.recording
        speed_factor = 1.0 if rec is None else rec.speed_factor * self.speed
        policy = None if self.policy is None else self.policy.name
        if (self.mode == Mode.RETOUCH or self.save_play) and self.begin_take is not None:
            kind = "retouch" if self.mode == Mode.RETOUCH else "motion-copying"
            # meta.alpha: the α at the take's start; the α of every tick is the take's /alpha
            meta = self.meta(
                kind,
                alpha=self.alpha if self.mode == Mode.RETOUCH else None,
                speed_factor=speed_factor,
                parent=self.recording_name if policy is None else None,
                operation=(
                    "retouched" if self.mode == Mode.RETOUCH else "copied" if policy is None else "policy-run"
                ),
                policy=policy,
            )
            run = self.segment_run
            if run is not None:  # the store splices it into the parent when it is finished
                seg = run.segment
                meta = meta.with_(
                    speed_factor=rec.speed_factor,
                    segment=(seg.start, seg.end),
                    edit_speed=seg.edit_speed,
                    blend=seg.blend,
                    pre_roll=seg.pre,
                    post_roll=seg.post,
                )
                self._open_take(meta, controller.units, ("alpha", "source_time"))
            elif self.mode == Mode.RETOUCH:  # α can change live: the take records it at every tick
                self._open_take(meta, controller.units, ("alpha",))
            else:
                self._open_take(meta, controller.units)
        self.controller, self.take_start = controller, self.ticks
        for unit in controller.driven:
            self.trackers.pop(unit, None)
        self.mode_start = self.time
        self._set_phase(RUN)

    def _open_take(self, meta, units, scalars: tuple[str, ...] = ()) -> None:
        """Start writing a take now (and its cameras, whose first frame is of this instant)."""
        self.finish_tick()  # the last tick's row is the take before's
        self._flush_frame()  # a frame due before the take is not the take's
        cameras = None if self.cameras is None else self.cameras.begin_take(self.time, self._scene_qpos)
        extra = {} if cameras is None else {"cameras": cameras}
        try:
            self.writer = self.begin_take(
                meta, units, self.config.joint_names, 1.0 / self.period, scalars=scalars, **extra
            )
        except BaseException:
            self._end_cameras(discard=True)
            raise

    def _end_cameras(self, discard: bool = False) -> None:
        """The take's last frame was asked for (``discard``: its frames are not wanted)."""
        if self.cameras is not None:
            self._flush_frame()
            self.cameras.end_take(discard)

    def _set_segment(self, command: c.SetSegment) -> str:
        from retouch_console.backend.edits.segment import Segment

        if self.mode in (Mode.PLAY, Mode.RETOUCH):
            raise RefusedError(f"cannot change the segment during {self.mode}; stop first")
        if command.start is None:
            self.segment = None
            self.text_version += 1
            return "segment cleared: ReTouch edits the whole recording"
        if command.end is None:
            raise RefusedError("a segment needs its end t1")
        segment = Segment(
            command.start,
            command.end,
            command.edit_speed,
            command.blend,
            command.pre_roll,
            command.post_roll,
            alpha=self.alpha,
        )
        if self.recording is not None:
            segment.check_within(self.recording.duration)
        self.segment, self.segment_lead_in = segment, bool(command.lead_in)
        self.text_version += 1
        return (
            f"segment {segment.start:g}-{segment.end:g} s at ×{segment.edit_speed:g},"
            f" blend {segment.blend:g} s"
        )

    def _stop_command(self) -> str:
        """The operator's Stop. Inside a segment edit it follows the rules of
        :mod:`.segment_edit` (discard before the segment; α falls, then splice, inside it)."""
        run = self.segment_run
        if run is None or self.mode != Mode.RETOUCH or self.phase != RUN:
            return self.stop()
        action = run.request_stop()
        if action == DISCARD:
            return self.discard("stopped before the segment began" if run.stops == 1 else "stopped twice")
        if action == FALL:
            text = (
                f"stopping inside the segment: α falls to 0 over {run.segment.ramp:g} s, the post-roll "
                f"({run.segment.post:g} s) plays, then what was done is spliced (Stop again discards it)"
            )
        else:
            text = (
                "stopping: the post-roll plays to its end, then the edit is spliced (Stop again discards it)"
            )
        self.say(text)
        return text

    def discard(self, why: str) -> str:
        """End a segment edit without saving anything (the parent stays as it is)."""
        self.finish_tick()
        writer, self.writer, self.take_failure = self.writer, None, None
        if writer is not None:
            self._end_cameras(discard=True)
            writer.abort()
        self._to_idle()
        text = f"segment edit discarded ({why}); the recording is unchanged"
        self.event(EventKind.TAKE_DISCARDED, text, reason=why, mode=Mode.RETOUCH)
        return text

    def stop(self) -> str:
        """End the running mode (save a take in progress) and hold every unit where it is.

        A take that cannot be saved (its journal failed) still ends the mode, and the failure
        is what it says and returns ("take not saved: ...")."""
        self.finish_tick()
        if self.take_failure is not None:
            return self._take_failed()
        if self.mode == Mode.IDLE:
            return "idle"
        try:
            saved, saving = self._finish_take()
        except RetouchError as exc:
            self.take_failure = str(exc)
            return self._take_failed()
        mode = self.mode
        self._to_idle()
        said = f"; saved as '{saved}'" if saved else "; saving the take" if saving else ""
        text = f"{mode} stopped{said}"
        if saving:
            self.event(EventKind.SAVING, text, mode=mode)
        else:
            self.say(text)
        return text

    def _finish_take(self, stopped: str | None = None) -> tuple[str | None, bool]:
        """Save the take in progress (``stopped``: the safe stop's reason, marked in the take):
        (the name it was saved as now, or None; whether the recorder saves it later)."""
        writer, self.writer = self.writer, None
        if writer is None:
            return None, False
        if writer.n_rows == 0:
            self._end_cameras(discard=True)
            writer.abort()
            self.event(EventKind.TAKE_DISCARDED, reason="the take ended before its first row", mode=self.mode)
            return None, False
        self._end_cameras()
        name = writer.finish() if stopped is None else writer.finish(stopped)
        if name is not None:
            self.saved(name, getattr(writer, "camera_note", None))
        return name, name is None

    def _take_failed(self) -> str:
        """The take's journal cannot be written (a full disk): its mode ends now, as a take that
        ended, and one message says why. What reached the disk stays in the journal, for the
        store's recovery (an incomplete recording at the next start); its cameras' file is
        finished, so that recovery attaches it. Returns the message."""
        failure, self.take_failure = self.take_failure, None
        writer, self.writer = self.writer, None
        if writer is not None:
            self._end_cameras()
            writer.keep_for_recovery()
        mode = self.mode
        if mode != Mode.IDLE:
            self._to_idle()
        text = f"take not saved: {failure}" + (f"; {mode} stopped" if mode != Mode.IDLE else "")
        self.event(EventKind.TAKE_NOT_SAVED, text, reason=failure, mode=mode)
        return text

    def saved(self, name: str, note: str | None = None) -> None:
        """A take was saved as ``name`` (called at once, or later for the recorder's takes);
        ``note``: one line on its cameras."""
        self.last_saved = name
        if note:
            self.camera_lines.append(note)
        self.event(EventKind.TAKE_SAVED, f"saved as '{name}'" + (f"; {note}" if note else ""), name=name)

    def _to_idle(self) -> None:
        self.finish_tick()
        self.controller = None
        self._drop_leader()
        self.segment_run = None
        if self.keeper is not None:
            self.keeper.let_go()
            self.keeper = None
        for unit in [u for u in self.values if u not in self.arms]:
            del self.values[unit]
        self._set_mode(Mode.IDLE)
        self._hold_all()

    def trip(self, reason: str) -> None:
        """Start a safe stop now (the take so far is saved; the reason is kept)."""
        self.finish_tick()  # the values of the tick that tripped are shown, its torques not applied
        if self.safety.state != OK:
            return
        self.safety.trip(reason)
        cause, mode = reason, self.mode
        if self.segment_run is not None and self.writer is not None:
            self._end_cameras(discard=True)
            self.writer.abort()  # a segment edit cut short is discarded, never spliced half-done
            self.writer, self.take_failure = None, None
            reason = f"{reason}; the segment edit was discarded"
            self.event(EventKind.TAKE_DISCARDED, reason="a safe stop cut the segment edit short", mode=mode)
        self.segment_run = None
        if self.keeper is not None:
            self.keeper.let_go()
            self.keeper = None
        lost = ""
        try:
            if self.take_failure is not None:
                raise RecordingError(self.take_failure)
            saved, saving = self._finish_take(stopped=reason)
        except RetouchError as exc:  # said with the safe stop, in its one message
            saved, saving, lost = None, False, f"; the take could not be saved ({exc})"
            line = f"take not saved: {exc}"
            self.event(EventKind.TAKE_NOT_SAVED, line, say=False, reason=str(exc), mode=mode)
            writer, self.writer, self.take_failure = self.writer, None, None
            if writer is not None:  # its journal failed: what fitted stays, for recovery
                self._end_cameras()
                writer.keep_for_recovery()
        if saving:
            self.event(EventKind.SAVING, mode=mode)
        self.controller = None
        self._drop_leader()
        self.trackers.clear()
        self._set_mode(Mode.IDLE)
        text = f"safe stop: {reason}" + (f"; take so far saved as '{saved}'" if saved else "") + lost
        self.event(EventKind.SAFE_STOP, text, reason=cause, name=saved or "")

    def _reset_safety(self) -> str:
        if self.safety.state == OK:
            return "safety is ok"
        for arm in self.arms.values():
            arm.resume()  # a real arm stays limp until told
        self.safety.reset()
        self._limp.clear()
        self._hold_all()
        text = "safety reset; holding where they are (Home brings the arms up slowly)"
        self.event(EventKind.SAFETY_RESET, text)
        return "safety reset"

    # ------------------------------------------------------------------ the tick

    def tick(self, consecutive_misses: int = 0) -> None:
        """One control period: read, control, check, apply, record.

        A real arm's fault (it has switched its torque off) starts a safe stop of the rest.
        The tick's results (the units' values, the take's row) are made by :meth:`finish_tick`:
        at the tick's end, or with :attr:`defer_results` after it.
        """
        self.finish_tick()
        if self.take_failure is not None:  # the last row could not be journaled: the take ends
            self._take_failed()
        try:
            self._tick(consecutive_misses)
        except HardwareError as exc:
            self.trip(str(exc))  # the faulty arm is limp and repeats its last reading from now on
            self.ticks += 1
            self.time = self.ticks * self.period

    def _tick(self, consecutive_misses: int) -> None:
        readings = {u: arm.read() for u, arm in self.rig.arms.items()}
        if self._frame_due is not None:
            self._flush_frame()
        safety = self.safety
        if safety.state != OK:
            self._safe_stop_tick(readings)
            return
        if self.phase == WAIT_HAND and self.rig.hands["leader"].target is not None:
            try:
                self.say(self._begin_record(readings))
            except RetouchError as exc:
                self._to_idle()
                self.refused(Mode.RECORD, str(exc), f"record refused: {exc}")
        torques: dict[str, np.ndarray] = {}
        velocities: dict[str, np.ndarray] = {}
        reason = safety.check_overruns(consecutive_misses) if consecutive_misses else None
        due = _Due()
        controller = self.controller
        shown: tuple[str, ...] = ()
        if controller is not None:
            leader = self.leader
            present = (
                {u: (leader.read() if u == "leader" else readings[u]) for u in controller.units}
                if leader is not None
                else readings
            )
            if self.mode == Mode.RETOUCH and self.phase == RUN:
                if self.segment_run is not None:  # the α schedule, at this tick's parent time
                    controller.set_alpha(self.segment_run.alpha(self.alpha))
                self._keep_editor(controller.alpha)
            step = controller.control(present)
            if step.faulted is not None:
                reason = reason or f"{self.mode} controller: {step.fault}"
            torques.update(step.torque_ref)
            velocities.update(step.velocity)
            due.main = (controller, step)
            shown = controller.units
        for unit, tracker in self.trackers.items():
            angle, velocity = self._reference(unit)
            step = tracker.control(readings[unit], angle, velocity)
            if step.faulted is not None:
                reason = reason or f"{unit}: {step.fault}"
            velocities[unit] = step.velocity[unit]
            torques[unit] = step.torque_ref[unit]
            # A recording shown as the leader is not overwritten by the held leader arm.
            if unit not in shown:
                due.held.append((unit, tracker.controller, step))
        self._due = due
        reason = safety.check_tick(readings, velocities, torques, reason)
        if reason is not None:
            self.trip(reason)
            self._safe_stop_tick(readings, observe=False)
            return
        for unit, arm in self.rig.arms.items():
            arm.apply(torques[unit])
        if self.writer is not None and controller is not None:
            time_s = (self.ticks - self.take_start) * self.period
            if self.segment_run is not None:  # α, and the parent time of this tick's row
                due.row = (self.writer, time_s, (controller.alpha, self.segment_run.parent_time()))
            elif self.mode == Mode.RETOUCH:  # the α this tick's command was computed with
                due.row = (self.writer, time_s, (controller.alpha,))
            else:
                due.row = (self.writer, time_s, ())
        if not self.defer_results:
            self.finish_tick()
        leader = self.leader
        if leader is not None and self.phase == RUN:
            leader.apply(self._zeros)
        self.ticks += 1
        self.time = self.ticks * self.period
        if self.cameras is not None:
            self._camera_tick()
        if leader is not None and leader.fault is not None:  # a policy's prediction it cannot follow
            self.trip(leader.fault)
            return
        self._advance_mode(readings)

    def finish_tick(self) -> None:
        """Make the last tick's results, once: its controllers' whole results (the control path
        made only what it applied and checked), the units' values, ``last_result`` and the
        take's row. A no-op when they are made. The loop's after-tick thread calls it while the
        loop sleeps; whatever reads or changes them calls it first: the engine's entry points
        (tick, handle, stop, discard, trip) and what a tick may do after its control (a new take,
        idle)."""
        due, self._due = self._due, None
        if due is None:
            return
        result = None
        if due.main is not None:
            controller, step = due.main
            result = self.last_result = controller.result(step)
            torque_ref = result.torque_ref
            for unit, response in result.responses.items():
                self._store_values(unit, response, torque_ref.get(unit))
        for unit, controller, step in due.held:
            r = controller.result(step)
            response, v = r.responses[unit], self.values[unit]
            v.angle, v.velocity = response.angle, response.velocity
            v.reaction_torque = response.reaction_torque
            v.torque_ref = r.torque_ref[unit]
        if due.row is not None and result is not None and self.take_failure is None:
            writer, time_s, scalars = due.row
            try:
                writer.append_tick(time_s, result, scalars)
            except RetouchError as exc:  # maybe in the after-tick thread: the loop's next tick ends it
                self.take_failure = str(exc)

    def _camera_tick(self) -> None:
        """Note a frame that is due: the state after this tick's period, which is the next row's
        (its take time). It is asked for once that period is stepped (:meth:`_flush_frame`): at
        the next tick's start, or when the take opens or ends before it."""
        if self.cameras.is_due(self.time):
            self._flush_frame()
            self._frame_due = (self.time, (self.ticks - self.take_start) * self.period)

    def _flush_frame(self) -> None:
        """Ask for the noted frame, of the scene as stepped now (see SimArm.step_with)."""
        due, self._frame_due = self._frame_due, None
        if due is None:
            return
        qpos = self._scene_qpos
        if self._scene_arm is not None:
            self._scene_arm.settle()
            if self.segment_run is not None and self.cameras.take:  # the splice's pose (segment_edit.py)
                qpos = self.segment_run.frame_qpos(due[1], qpos, self._scene_arm)
        failure = self.cameras.tick(*due, qpos)
        if failure is not None:
            self.camera_lines.append(failure)
            self.say(failure)

    def _keep_editor(self, alpha: float) -> None:
        """At α = 1 the follower-editor pair has no anchor to the recording: a simulated editor
        nobody holds is held by its virtual hand along the recorded motion (never left to drift
        into a safe stop). A real editor is held by its operator."""
        hand = self.rig.hands.get("editor")
        if hand is None:
            return
        if not keeps_editor(alpha):
            if self.keeper is not None:
                self.keeper.let_go()
                self.keeper = None
            return
        if self.keeper is None:
            keeper = EditorKeeper(self.arms["editor"], hand)
            if not keeper.free:
                return  # someone holds the editor
            self.keeper = keeper
            self.say("α = 1 and nobody holds the editor: its virtual hand keeps it on the recorded motion")
        if self.keeper.free:
            self.keeper.keep(self.leader.read().angle)
        else:
            self.keeper = None  # someone took the editor's hand

    def _store_values(self, unit: str, response, torque_ref) -> None:
        v = self.values.get(unit)
        if v is None:  # a recorded leader without a simulated leader arm
            v = self.values[unit] = UnitValues(
                response.angle, response.velocity, response.reaction_torque, None
            )
        v.angle, v.velocity, v.reaction_torque = response.angle, response.velocity, response.reaction_torque
        v.torque_ref = self._zeros if torque_ref is None else torque_ref

    def _advance_mode(self, readings: Mapping[str, UnitReading]) -> None:
        if self.phase == RELEASE and self._eased(list(self.arms)):
            now = self._read()
            for unit in self.arms:
                seconds = self._home_seconds(now[unit].angle, self.rig.home)
                self._track(unit, now[unit], self.rig.home, seconds)
            self._set_phase(EASE_IN)
        elif self.phase == EASE_IN:
            if self.mode == Mode.HOME:
                units = list(self.arms)
            else:
                units = [u for u, path in self.paths.items() if path.duration > 0]
            if self._eased(units):
                if self.mode == Mode.HOME:
                    self._to_idle()
                    self.say("home")
                else:
                    self._begin_motion(self._read())
        elif self.leader is not None and (
            self.leader.finished or (self.segment_run is not None and self.segment_run.done)
        ):
            self.stop()

    def _safe_stop_tick(self, readings: Mapping[str, UnitReading], observe: bool = True) -> None:
        for unit, reading in readings.items():
            if observe:
                self.safety.observe(unit, reading.angle)
        for unit, arm in self.arms.items():
            torque = self.safety.safe_torque(unit)
            if torque is None:
                if unit not in self._limp:  # once: a real arm's torque off is a bus write
                    arm.torque_off()
                    self._limp.add(unit)
                torque = np.zeros(self.n)
            self.values[unit].torque_ref = torque
            self.values[unit].angle = readings[unit].angle
            arm.apply(torque)
        if self.safety.advance():
            for unit, arm in self.arms.items():
                arm.torque_off()
                self._limp.add(unit)
            self.text_version += 1
        self.ticks += 1
        self.time = self.ticks * self.period
        if self.cameras is not None:
            self._camera_tick()

    # ------------------------------------------------------------------ progress

    @property
    def recording_time(self) -> float:
        """Position in the playing recording [s] (0 when none plays); in a segment edit, the
        parent's own time of the row being replayed."""
        if self.leader is None or self.phase != RUN:
            return 0.0
        return self.segment_run.parent_time() if self.segment_run is not None else self.leader.time

    @property
    def recording_duration(self) -> float:
        if self.segment_run is not None and self.recording is not None:
            return self.recording.duration  # the parent's own timeline
        if self.leader is not None:
            return self.leader.duration
        if self.recording is not None:
            return self.recording.duration / self.speed
        return 0.0

    @property
    def safety_state(self) -> str:
        return self.safety.state

    def is_off(self) -> bool:
        return self.safety.state == OFF


def assemble_engine(
    config,
    params: ControlParams,
    *,
    store=None,
    takes=None,
    units: tuple[str, ...] | None = None,
    scene=None,
    seed: int | None = None,
    noise_std: float | None = None,
    hardware: Mapping | None = None,
    cameras=None,
    camera_folder=None,
    camera_paced: bool | None = None,
    camera_board: str | None = None,
    save_play: bool = False,
) -> Engine:
    """The one way an engine is built, for the loop's process (``worker.build_engine``) and for
    headless runs (``headless.make_engine``): the rig (``build_sim_rig``: ``units``, None = all
    three; ``hardware``: the units on real arms, opened by the caller), the engine over it, and
    with ``cameras`` (a ``CameraChoice``) their process (``engine.camera_process``; stop it with
    ``headless.close_cameras``), writing into ``camera_folder``, paced when ``camera_paced``
    (None: when a unit is a real arm), keeping its latest frames on the board ``camera_board``.
    """
    from retouch_console.backend.runtime.cameras import resolve_choice
    from retouch_console.backend.runtime.rig import build_sim_rig

    hardware = dict(hardware or {})
    sim = devices = None
    if cameras is not None:
        sim, devices = resolve_choice(config.cameras, cameras, "follower" not in hardware)
    chosen = {} if units is None else {"units": units}
    rig = build_sim_rig(
        config,
        scene=scene,
        seed=seed,
        noise_std=noise_std,
        period=params.period,
        hardware=hardware,
        cameras=sim,
        **chosen,
    )
    engine = Engine(rig, params, store, takes=takes, save_play=save_play)
    engine.camera_process = None
    if cameras is not None:
        from retouch_console.backend.runtime.camera_process import start_cameras

        paced = not rig.simulated if camera_paced is None else camera_paced
        process = start_cameras(
            config, rig, sim, devices, camera_folder, paced=paced, board_name=camera_board
        )
        engine.camera_process, engine.cameras = process, process.feed
    return engine
