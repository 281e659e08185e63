"""One trial of the transfer: motion-copy a recording on the follower in a (randomized) scene,
let the tube settle, and judge it. Also the watch that tells whether the tube was ever lifted.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace

import numpy as np

from retouch_console.backend.learn.policy_leader import LeadingPolicy
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.engine import RUN
from retouch_console.backend.runtime.headless import make_engine, run_engine
from retouch_console.backend.tasks.detector import TubePose, Verdict, bottom_height, judge
from retouch_console.backend.tasks.scene import TUBE_BODY, SceneVariation
from retouch_console.backend.tasks.scenes import task_scene
from retouch_console.backend.tasks.task_config import TubeTask
from retouch_console.robot.config import RobotConfig


def tube_pose(rig) -> TubePose:
    """The tube's pose in the follower's scene, now."""
    arm = rig.follower
    body = rig.objects[TUBE_BODY]
    return TubePose.from_matrix(arm.data.xpos[body].copy(), arm.data.xmat[body].reshape(3, 3).copy())


class TubeWatch:
    """Watches the tube at every tick of the follower (a hook): its highest bottom [m]."""

    def __init__(self, task: TubeTask, rig) -> None:
        self.task, self.rig = task, rig
        self.start = bottom_height(task, tube_pose(rig))
        self.highest = self.start
        rig.follower.add_hook(self._watch)

    def _watch(self, arm) -> None:
        self.highest = max(self.highest, bottom_height(self.task, tube_pose(self.rig)))

    @property
    def lifted(self) -> bool:
        """True once the tube's bottom rose ``lift_height`` above its start."""
        return self.highest - self.start >= self.task.lift_height


def judge_rig(task: TubeTask, rig, watch: TubeWatch | None = None) -> Verdict:
    """Judge the tube's pose now (lifted = the watch's verdict, or True without a watch)."""
    return judge(task, tube_pose(rig), lifted=True if watch is None else watch.lifted)


@dataclass(frozen=True)
class TrialResult:
    """A trial's verdict and the follower's response during the motion: time (N,) [s] from the
    motion's start, angle and reaction torque (N, n_joints) [rad, N·m]."""

    seed: int
    verdict: Verdict
    note: str | None
    time: np.ndarray
    angle: np.ndarray
    reaction_torque: np.ndarray
    #: a policy's predictions used and those that came late (0, 0 for a recording)
    policy_steps: int = 0
    late: int = 0
    #: the SHA-256 of the traces at every tick, kept when they are thinned ("": not yet taken)
    traces_sha256: str = ""

    def digest(self) -> str:
        """The SHA-256 (hex) of the traces at every tick (time, angle, reaction torque as
        float64): two runs whose digests agree followed the same path to the bit."""
        if self.traces_sha256:
            return self.traces_sha256
        digest = hashlib.sha256()
        for array in (self.time, self.angle, self.reaction_torque):
            digest.update(np.ascontiguousarray(array, dtype=np.float64).tobytes())
        return digest.hexdigest()

    def thinned(self, every: int) -> TrialResult:
        """The same trial with every ``every``-th row of its traces (what the figures need),
        its digest taken of all of them first."""
        if every <= 1:
            return replace(self, traces_sha256=self.digest())
        return replace(
            self,
            time=self.time[::every].copy(),
            angle=self.angle[::every].copy(),
            reaction_torque=self.reaction_torque[::every].copy(),
            traces_sha256=self.digest(),
        )


def variation_for(task: TubeTask, seed: int) -> tuple[SceneVariation, float]:
    """A trial's randomization from its seed: the scene variation and the encoder noise [rad]."""
    rng = np.random.default_rng(seed)
    offset = rng.uniform(-task.tube_offset, task.tube_offset, 2)
    scale = 1.0 + rng.uniform(-task.friction_scale, task.friction_scale)
    return SceneVariation((float(offset[0]), float(offset[1])), float(scale)), task.noise_std


def select_lead(engine, lead) -> None:
    """Select ``lead`` in ``engine``: a store ``Recording`` (motion copying) or a
    ``LeadingPolicy`` (the policy as the leader)."""
    if isinstance(lead, LeadingPolicy):
        engine.use_policy(lead)
    else:
        engine.use_recording(lead, lead.meta.name)


def run_trial(
    config: RobotConfig,
    task: TubeTask,
    recording,
    *,
    seed: int,
    randomize: bool = True,
    scene_builder=None,
    observer=None,
) -> TrialResult:
    """Motion-copy ``recording`` once on a follower in the scene randomized by ``seed``.

    The follower eases into the recording's first pose, copies the motion, then holds while the
    tube settles for ``settle_seconds``; the tube is judged then. observer(engine), if given,
    is called every tick of the motion. ``recording`` may be a ``LeadingPolicy``: the policy
    leads instead (it starts where its training recordings started).
    """
    variation, noise = variation_for(task, seed) if randomize else (SceneVariation(), 0.0)
    builder = scene_builder or task_scene(task, variation)
    engine = make_engine(config, None, ("follower",), scene=builder, seed=seed)
    for arm in engine.arms.values():
        arm.noise_std = noise
    watch = TubeWatch(task, engine.rig)
    select_lead(engine, recording)
    engine.handle(c.SetMode(Mode.PLAY))
    times, angles, torques = [], [], []
    leader = engine.leader
    limit = int(round((config.safety.ease_in_seconds + recording.duration + 1.0) / engine.period))
    for _ in range(limit):
        engine.tick()
        if engine.mode == Mode.IDLE:
            break
        if engine.phase == RUN:
            if observer is not None:
                observer(engine)
            v = engine.values["follower"]
            times.append(engine.recording_time)
            angles.append(v.angle.copy())
            torques.append(v.reaction_torque.copy())
    run_engine(engine, task.settle_seconds)
    verdict = judge_rig(task, engine.rig, watch)
    note = engine.safety.reason or (engine.message if not times else None)
    steps, late = getattr(leader, "steps", 0), getattr(leader, "late", 0)
    return TrialResult(seed, verdict, note, np.array(times), np.array(angles), np.array(torques), steps, late)


def warm_worker() -> None:
    """What a fan-out's worker does before its first trial: import what a trial runs and run a
    short trial (a tenth of a second holding the home pose), so its scene, controller and
    compiled kernels are loaded and no real trial's time includes them."""
    from retouch_console.backend.tasks.task_config import load_task
    from retouch_console.robot import load_robot

    config = load_robot()
    run_trial(config, load_task(), still_recording(config, 0.1), seed=0)


def still_recording(config: RobotConfig, seconds: float):
    """A recording of ``seconds`` [s] that holds the robot's home pose at rest."""
    from retouch_console.backend.store import CommandTrack, Recording, RecordingMeta, UnitTrack

    period = config.control.period
    n = max(2, int(round(seconds / period)))
    angle = np.tile(np.asarray(config.runtime.home, dtype=float), (n, 1))
    zeros = np.zeros_like(angle)
    track = UnitTrack(angle, zeros, zeros, zeros)
    meta = RecordingMeta(robot=config.name, backend="simulation", controller="bilateral", name="still")
    units = {"leader": track, "follower": track}
    return Recording(np.arange(n) * period, 1.0 / period, tuple(config.joint_names), units,
                     CommandTrack(angle, zeros, zeros), meta)


def copy_trial(config: RobotConfig, task: TubeTask, recording, seed: int) -> TrialResult:
    """One randomized trial of ``recording`` (or a ``LeadingPolicy``) by its seed: what a worker
    of a fan-out runs (module-level, so a Ray task names it instead of shipping it). Its traces
    come back at ``task.trace_rate`` (a 24 s trial pickles to 1.6 MB at every tick, 0.33 MB at
    100 Hz), their digest of every tick, so a serial run and a fan-out return the same."""
    every = max(1, int(round(1.0 / (config.control.period * task.trace_rate))))
    return run_trial(config, task, recording, seed=seed).thinned(every)


@dataclass(frozen=True)
class SessionResult:
    """A ReTouch session: the saved recording's name, the tube's verdict in the session itself,
    the operator's largest deliberate push [N], largest resistance of the holding hand [N] and
    largest turn [N·m]."""

    name: str | None
    verdict: Verdict
    max_push: float
    note: str | None
    max_hold: float = 0.0
    max_turn: float = 0.0


def run_retouch_session(
    config: RobotConfig,
    task: TubeTask,
    store,
    recording,
    name: str,
    *,
    seed: int = 0,
    segment=None,
    alpha: float | None = None,
):
    """ReTouch ``recording`` once with the scripted editor operator; the result is saved in
    ``store`` (the engine names it). The follower's scene is the task's nominal scene.
    segment: a ``SetSegment`` to edit only that segment (the result is the spliced recording);
    alpha: the ReTouch ratio (None: the configured one). ``recording`` may be a
    ``LeadingPolicy``: the operator corrects what the policy does (policy-led ReTouch)."""
    from retouch_console.backend.tasks.editor_operator import EditorOperator

    engine = make_engine(config, store, ("follower", "editor"), scene=task_scene(task), seed=seed)
    watch = TubeWatch(task, engine.rig)

    def look():
        return tube_pose(engine.rig), engine.values["follower"].reaction_torque

    operator = EditorOperator(task, engine.arms["editor"], look, lambda: engine.time)
    if isinstance(recording, LeadingPolicy):
        engine.use_policy(recording)
    else:
        engine.use_recording(recording, name)
    if alpha is not None:
        engine.handle(c.SetAlpha(alpha))
    if segment is not None:
        engine.handle(segment)
    engine.handle(c.SetMode(Mode.RETOUCH))
    most = hold = turn = 0.0
    limit = int(round((config.safety.ease_in_seconds + engine.leader.duration + 1.0) / engine.period))
    for _ in range(limit):
        engine.tick()
        most = max(most, float(np.linalg.norm(operator.pushing)))
        hold = max(hold, float(np.linalg.norm(operator.force - operator.pushing)))
        turn = max(turn, float(np.linalg.norm(operator.torque)))
        if engine.mode == Mode.IDLE:
            break
    run_engine(engine, task.settle_seconds)
    verdict = judge_rig(task, engine.rig, watch)
    return SessionResult(engine.last_saved, verdict, most, engine.safety.reason, hold, turn)
