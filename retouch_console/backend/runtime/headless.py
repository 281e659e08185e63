"""Headless runs, as fast as possible on the simulation: record a take, motion-copy, ReTouch.

The operator's hands are scripts: a :class:`WaypointScript` on the leader's virtual hand while
recording; a :class:`HandPush` on the editor's hand during ReTouch. A unit on a real arm has
no virtual hand (the operator moves it), and a run with one holds real time unless told not
to (``paced=False``: an emulated bus whose physics advances with the host's ticks). Every run
writes its result through the store (unless told not to) and returns a :class:`RunSummary`.
The same functions serve ``retouch-console record / copy / retouch`` and the headless benchmark.
"""

from __future__ import annotations

import math
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from retouch_console.backend.learn.policy_leader import LeadingPolicy
from retouch_console.backend.plants.hardware_arm import HardwareArm
from retouch_console.backend.plants.virtual_hand import HandPush, WaypointScript
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.cameras import CameraChoice
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.controllers import load_params
from retouch_console.backend.runtime.engine import MIN_JERK_PEAK, Engine, assemble_engine
from retouch_console.backend.runtime.state import Phase
from retouch_console.backend.runtime.timing import LoopClock
from retouch_console.errors import ConfigError, RefusedError

#: Built-in leader-hand scripts: waypoints as fractions of the take (t) and offsets [m] from the
#: hand's start; gripper 0 open .. 1 closed.
SCRIPTS: dict[str, tuple[list[float], list[list[float]], list[float]]] = {
    # forward, down onto the desk, squeeze, hold, up, back
    "press": (
        [0.0, 0.15, 0.4, 0.55, 0.7, 0.85, 1.0],
        [[0, 0, 0], [0.05, 0, 0], [0.05, 0, -0.2], [0.05, 0, -0.2], [0.05, 0, -0.2], [0.05, 0, 0], [0, 0, 0]],
        [0.0, 0.0, 0.0, 1.0, 1.0, 0.0, 0.0],
    ),
    # a loop in free space: out, across, up, back
    "reach": (
        [0.0, 0.25, 0.5, 0.75, 1.0],
        [[0, 0, 0], [0.06, 0.05, 0], [0.06, -0.05, -0.04], [0.0, -0.04, 0.03], [0, 0, 0]],
        [0.0, 0.0, 1.0, 1.0, 0.0],
    ),
}


@dataclass(frozen=True)
class RunSummary:
    """What a headless run did.

    name: the saved recording (None if not saved); simulated [s] (ease-in included), wall [s] and
    cpu [s] (this process, every thread) time; motion [s]: the recorded or replayed part;
    tracking_rms [rad] (n_joints,): the follower's rms distance from the command (copy, ReTouch)
    or from the leader (record); safety: the safe stop's reason, if one tripped.
    """

    operation: str
    name: str | None
    simulated: float
    wall: float
    motion: float
    tracking_rms: np.ndarray
    safety: str | None
    cpu: float = 0.0

    @property
    def realtime_factor(self) -> float:
        """Simulated seconds per wall second."""
        return self.simulated / self.wall if self.wall > 0 else float("inf")

    @property
    def cpu_factor(self) -> float:
        """Simulated seconds per second of this process's CPU time (what a shared machine's other
        work does not inflate; the journal's thread is included)."""
        return self.simulated / self.cpu if self.cpu > 0 else float("inf")


@contextmanager
def quick_lock_handover(interval: float = 1e-4):
    """Shorten the interpreter's switch interval [s] while a run journals a take.

    The journal's writer thread wakes a few times a second; with the default 5 ms interval each
    wake-up stalls an as-fast-as-possible loop by ≈ 5 ms (measured: 50 µs per appended row).
    """
    previous = sys.getswitchinterval()
    sys.setswitchinterval(interval)
    try:
        yield
    finally:
        sys.setswitchinterval(previous)



def script_minimum_seconds(name: str, jacobian: np.ndarray, velocity_limit: np.ndarray) -> float:
    """The shortest take [s] in which script ``name`` keeps every joint within ``velocity_limit``.

    jacobian (3, n) [m/rad]: the hand's linear velocity per joint at the start pose;
    velocity_limit (n,) [rad/s]: what each joint may plan. Each segment's peak hand velocity
    (a minimum-jerk blend peaks at 15/8 of its mean) is mapped to joint speeds by the
    Jacobian's pseudo-inverse (the least joint motion that moves the hand so).
    """
    fractions, offsets, _ = SCRIPTS[name]
    inverse = np.linalg.pinv(np.asarray(jacobian, dtype=float))
    steps = np.diff(np.asarray(offsets, dtype=float), axis=0)
    shares = np.diff(np.asarray(fractions, dtype=float))
    joint_steps = np.abs(steps @ inverse.T)  # (segments, n) [rad] per segment
    needed = MIN_JERK_PEAK * joint_steps / shares[:, None] / np.asarray(velocity_limit, dtype=float)
    return float(needed.max()) if needed.size else 0.0


def script_for(
    name: str,
    start: np.ndarray,
    seconds: float,
    *,
    jacobian: np.ndarray | None = None,
    velocity_limit: np.ndarray | None = None,
) -> WaypointScript:
    """A built-in script (see :data:`SCRIPTS`) from the hand's start [m], lasting ``seconds``.

    With the hand's ``jacobian`` (3, n) at the start and the joints' planned ``velocity_limit``
    (n,) [rad/s], a take too short for the script to stay within them is refused.
    """
    if name not in SCRIPTS:
        raise ConfigError(f"unknown hand script '{name}' (known: {', '.join(SCRIPTS)})")
    if not (np.isfinite(seconds) and seconds > 0):
        raise ConfigError("a take needs a duration > 0 s")
    if jacobian is not None and velocity_limit is not None:
        shortest = script_minimum_seconds(name, jacobian, velocity_limit)
        if seconds < shortest:
            at_least = math.ceil(shortest * 10) / 10
            raise ConfigError(
                f"--seconds {seconds:g}: the '{name}' script needs at least {at_least:.1f} s"
                f" to keep every joint within {float(np.min(velocity_limit)):.2f} rad/s"
            )
    fractions, offsets, grippers = SCRIPTS[name]
    times = np.array(fractions) * seconds
    return WaypointScript(times, start + np.array(offsets, dtype=float), grippers=np.array(grippers))


def make_engine(
    config,
    store,
    units: tuple[str, ...],
    *,
    profile: str | None = None,
    scene=None,
    seed: int | None = None,
    save_play: bool = False,
    hardware: dict[str, HardwareArm] | None = None,
    cameras: CameraChoice | None = None,
) -> Engine:
    """An engine over a rig of just ``units`` (headless runs drive no unit they do not need).

    hardware: units on real arms (opened by the caller, who closes them), among ``units``.
    cameras: the cameras every take records (None: none); their process starts here and ends
    with :func:`close_cameras`, which the caller calls.
    """
    params, _ = load_params(config, profile)
    return assemble_engine(
        config,
        params,
        store=store,
        units=units,
        scene=scene,
        seed=seed,
        hardware=hardware,
        cameras=cameras,
        camera_folder=None if cameras is None else store.journal_dir,
        save_play=save_play,
    )


def close_cameras(engine: Engine) -> str | None:
    """Stop the engine's camera process, if it has one (after its last take); a problem or None."""
    process = getattr(engine, "camera_process", None)
    engine.camera_process = engine.cameras = None
    return None if process is None else process.stop()


def _clock(engine: Engine, paced: bool | None) -> LoopClock | None:
    """A real-time clock when ``paced`` (None: when a unit is a real arm), else None."""
    if paced is None:
        paced = not engine.rig.simulated
    if engine.cameras is not None:  # a paced run drops late frames, an unpaced one waits for them
        engine.cameras.paced = paced
    return LoopClock(engine.period, True) if paced else None


def _tick(engine: Engine, clock: LoopClock | None) -> None:
    if clock is None:
        engine.tick()
        return
    clock.wait()
    engine.tick(clock.consecutive_misses)
    clock.done()


Progress = Callable[[float, float], None]


def run_engine(
    engine: Engine, seconds: float, progress: Progress | None = None, until_idle: bool = False
) -> None:
    """Tick for ``seconds`` of simulated time (or until the mode ends, with until_idle)."""
    ticks = int(round(seconds / engine.period))
    for k in range(ticks):
        engine.tick()
        if progress is not None and k % 250 == 0:
            progress(k * engine.period, seconds)
        if until_idle and engine.mode == Mode.IDLE:
            break
    if progress is not None:
        progress(seconds, seconds)


def _rms(a: list[np.ndarray], b: list[np.ndarray], n: int) -> np.ndarray:
    if not a:
        return np.zeros(n)
    return np.sqrt(np.mean((np.array(a) - np.array(b)) ** 2, axis=0))


def record_take(
    engine: Engine,
    script: WaypointScript | None,
    seconds: float,
    progress: Progress | None = None,
    *,
    paced: bool | None = None,
) -> RunSummary:
    """Bilateral control for ``seconds`` with the leader's hand on ``script``; saves the take.

    A real leader has no virtual hand: the operator moves it (``script`` is not used).
    paced: hold real time (None: when a unit is a real arm).
    """
    with quick_lock_handover():
        return _record(engine, script, seconds, progress, _clock(engine, paced))


def _record(engine, script, seconds, progress, clock) -> RunSummary:
    start, cpu = time.perf_counter(), time.process_time()
    engine.handle(c.SetMode(Mode.RECORD))
    hand = engine.rig.hands.get("leader")
    if hand is not None and script is not None:
        hand.follow(script)
    leader, follower = [], []
    ticks = int(round(seconds / engine.period))
    for k in range(ticks):
        _tick(engine, clock)
        if engine.mode != Mode.RECORD:
            break
        leader.append(engine.values["leader"].angle)
        follower.append(engine.values["follower"].angle)
        if progress is not None and k % 250 == 0:
            progress(k * engine.period, seconds)
    if engine.mode == Mode.RECORD:
        engine.handle(c.Stop())
    if progress is not None:
        progress(seconds, seconds)
    return RunSummary(
        "record",
        engine.last_saved,
        engine.time,
        time.perf_counter() - start,
        len(leader) * engine.period,
        _rms(leader, follower, engine.n),
        engine.safety.reason,
        time.process_time() - cpu,
    )


def replay(
    engine: Engine,
    mode: Mode,
    recording,
    name: str | None,
    *,
    speed: float = 1.0,
    alpha: float | None = None,
    push: tuple[np.ndarray, float, float] | None = None,
    progress: Progress | None = None,
    paced: bool | None = None,
    segment: c.SetSegment | None = None,
) -> RunSummary:
    """Motion copying (Mode.PLAY) or ReTouch (Mode.RETOUCH) of a recording at ×speed, after the ease-in.

    recording: a store ``Recording``, or a ``LeadingPolicy`` that leads instead (its run is
    saved with the policy's name in its lineage). push: (force [N] (3,), t0 [s], t1 [s]) on the
    editor's hand, in the recording's time.
    paced: hold real time (None: when a unit is a real arm). segment: ReTouch only that
    segment, at its edit speed; the result saved is the spliced recording.
    """
    with quick_lock_handover():
        return _replay(
            engine, mode, recording, name, speed, alpha, push, progress, _clock(engine, paced), segment
        )


def _replay(engine, mode, recording, name, speed, alpha, push, progress, clock, segment=None) -> RunSummary:
    start, cpu = time.perf_counter(), time.process_time()
    if isinstance(recording, LeadingPolicy):
        engine.use_policy(recording)
        engine.policy_waits = clock is None  # a paced run keeps real time: late = held
    else:
        engine.use_recording(recording, name)
    engine.handle(c.SetSpeed(speed))
    if alpha is not None:
        engine.handle(c.SetAlpha(alpha))
    if segment is not None:
        engine.handle(segment)
    if push is not None:
        if "editor" not in engine.arms:
            raise RefusedError("a push needs the editor")
        if not engine.arms["editor"].simulated:
            raise RefusedError("a push needs a simulated editor (a real one is pushed by hand)")
        HandPush(engine.arms["editor"], push[0], push[1], push[2], lambda: engine.recording_time)
    engine.handle(c.SetMode(mode))
    played = engine.leader.duration if engine.leader is not None else recording.duration / speed
    total = engine.config.safety.ease_in_seconds + played + 2 * engine.period
    command, follower = [], []
    ticks = int(round(total / engine.period))
    for k in range(ticks):
        _tick(engine, clock)
        if engine.mode == Mode.IDLE:
            break
        if engine.phase == Phase.RUN and engine.last_result is not None:
            command.append(engine.last_result.command.angle)
            follower.append(engine.values["follower"].angle)
        if progress is not None and k % 250 == 0:
            progress(k * engine.period, total)
    if engine.mode != Mode.IDLE:
        engine.handle(c.Stop())
    if progress is not None:
        progress(total, total)
    saved = engine.last_saved if (mode == Mode.RETOUCH or engine.save_play) else None
    return RunSummary(
        "copy" if mode == Mode.PLAY else "retouched",
        saved,
        engine.time,
        time.perf_counter() - start,
        len(command) * engine.period,
        _rms(command, follower, engine.n),
        engine.safety.reason,
        time.process_time() - cpu,
    )
