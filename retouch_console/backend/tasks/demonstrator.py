"""The scripted demonstrator: a virtual hand on the leader performs the whole transfer through
four-channel bilateral control, and the take is the original recording.

The hand follows the plan's key poses (:mod:`.plan`) from the robot's home pose and back:
approach, reach, grasp, lift, carry, align, insert, release, retreat, home (≈ 24 s). The follower,
in the task's scene, does the work; the leader touches nothing but the hand, and feels the
tube through the bilateral force channel.
"""

from __future__ import annotations

import tempfile
from dataclasses import dataclass

import mujoco
import numpy as np

from retouch_console.backend.plants.virtual_hand import HandGains, WaypointScript, min_jerk
from retouch_console.backend.runtime.headless import make_engine, record_take, run_engine
from retouch_console.backend.runtime.rig import home_pose
from retouch_console.backend.tasks.detector import axis_at_height
from retouch_console.backend.tasks.ik import SiteIK
from retouch_console.backend.tasks.plan import TransferPlan, Waypoints
from retouch_console.backend.tasks.scene import SceneVariation
from retouch_console.backend.tasks.scenes import task_scene
from retouch_console.backend.tasks.task_config import TubeTask, load_take_bounds, load_task
from retouch_console.backend.tasks.trial import TubeWatch, judge_rig, tube_pose
from retouch_console.robot.config import RobotConfig
from retouch_console.robot.description import arm_model

#: The original demonstration's name in a recording store.
DEMO_NAME = "tube-transfer-demo"
#: The posture hand's spring [N·m/rad] and damper [N·m·s/rad]: weak next to the hand's pull.
POSTURE_STIFFNESS, POSTURE_DAMPING = 1.0, 0.05
#: The demonstrator's firm squeeze of the leader's gripper while holding the tube [N·m].
GRIP_TORQUE = 0.6
#: The demonstrator's alignment: reaction delay [s], integral gain [1/s], top correction rate [m/s].
ALIGN_DELAY, ALIGN_GAIN, ALIGN_MAX_RATE = 0.2, 2.0, 0.01
#: Mixed into a seeded demonstration's seed so its draws never repeat the encoders' noise.
_STREAM = 0xDE30
#: The waypoints the hand aims at where it sees the tube (approach, reach, grasp, lift: the tube's
#: start moved, the hand goes there; from the carry on it aims at the target hole as nominal).
_AT_THE_TUBE = slice(1, 5)


@dataclass(frozen=True)
class DemoVariation:
    """One seeded demonstration: the scene as a trial randomizes it (the tube and rack A moved
    by tube_offset (x, y) [m], every friction × friction_scale, within ``[randomization]``), the
    hand's segment durations × segment_factors (K − 1,) (``[takes] timing_jitter``, the motion's
    total kept), and the encoders' noise [rad] on both arms."""

    seed: int
    tube_offset: tuple[float, float]
    friction_scale: float
    segment_factors: np.ndarray
    noise_std: float

    def scene_variation(self) -> SceneVariation:
        return SceneVariation(self.tube_offset, self.friction_scale)

    def describe(self) -> str:
        x, y = self.tube_offset
        f = self.segment_factors
        return (
            f"seed {self.seed}: tube ({x * 1e3:+.2f}, {y * 1e3:+.2f}) mm,"
            f" friction ×{self.friction_scale:.3f},"
            f" segment times ×{f.min():.3f}..×{f.max():.3f}, encoder noise {self.noise_std * 1e3:g} mrad"
        )


def demo_variation(task: TubeTask, seed: int, segments: int) -> DemoVariation:
    """The variation of demonstration seed ``seed`` for a script of ``segments`` segments: every
    draw uniform within the trials' randomization (tube, friction) and the takes' timing jitter,
    in a fixed order (the same seed, the same demonstration bit for bit)."""
    rng = np.random.default_rng([_STREAM, int(seed)])
    offset = rng.uniform(-task.tube_offset, task.tube_offset, 2)
    scale = 1.0 + rng.uniform(-task.friction_scale, task.friction_scale)
    jitter = load_take_bounds().timing_jitter
    factors = 1.0 + rng.uniform(-jitter, jitter, segments)
    tube = (float(offset[0]), float(offset[1]))
    return DemoVariation(int(seed), tube, float(scale), factors, task.noise_std)


def varied_waypoints(waypoints: Waypoints, variation: DemoVariation | None) -> Waypoints:
    """``waypoints`` as the varied demonstration's hand goes through them: the segments re-timed
    (each × its factor, scaled back to the whole's length) and the poses at the tube moved with
    it. None: the waypoints as they are."""
    if variation is None:
        return waypoints
    durations = np.diff(waypoints.times) * variation.segment_factors
    durations *= waypoints.duration / durations.sum()
    times = np.concatenate([[0.0], np.cumsum(durations)])
    times[-1] = waypoints.duration  # the sum's rounding: the take ends where the nominal does
    positions = waypoints.positions.copy()
    positions[_AT_THE_TUBE, :2] += np.asarray(variation.tube_offset)
    return Waypoints(times, positions, waypoints.quaternions, waypoints.fingers, waypoints.phases)


def home_hand_pose(config: RobotConfig) -> tuple[np.ndarray, np.ndarray]:
    """The hand site's position [m] and rotation at the home pose (the arm's base at the origin)."""
    model = arm_model(config)
    data = mujoco.MjData(model)
    home = home_pose(config)
    for name, angle in zip(config.joint_names, home):
        data.qpos[model.joint(name).qposadr[0]] = angle
    mujoco.mj_kinematics(model, data)
    site = model.site("hand").id
    return data.site_xpos[site].copy(), data.site_xmat[site].reshape(3, 3).copy()


class PostureHand:
    """The demonstrator's other hand: a weak joint-space spring on the leader's arm joints towards
    the plan's inverse-kinematics posture (it settles the arm's redundancy, the twist of the
    forearm, as a person steadies the elbow), and a firm squeeze of the gripper while the tube is
    held. stiffness [N·m/rad], damping [N·m·s/rad]; grip(t): closing torque [N·m] at time t."""

    def __init__(
        self, arm, times: np.ndarray, postures: np.ndarray, stiffness: float, damping: float, clock, grip=None
    ):
        self.times, self.postures = np.asarray(times), np.asarray(postures)
        self.stiffness, self.damping, self.clock = stiffness, damping, clock
        self.grip = grip
        self.arm = arm
        arm.add_hook(self._push)

    def target(self, t: float) -> np.ndarray:
        """The posture [rad] (n_arm,) at time ``t`` [s], eased between key postures."""
        i = int(np.searchsorted(self.times, t, side="right"))
        if i == 0 or i == len(self.times):
            return self.postures[0 if i == 0 else -1]
        t0, t1 = self.times[i - 1], self.times[i]
        s = min_jerk((t - t0) / (t1 - t0))
        return self.postures[i - 1] + s * (self.postures[i] - self.postures[i - 1])

    def _push(self, arm) -> None:
        n = self.postures.shape[1]
        q, v = arm.data.qpos[arm.qpos_adr[:n]], arm.data.qvel[arm.dof_adr[:n]]
        torque = np.zeros(arm.n_joints)
        t = self.clock()
        torque[:n] = self.stiffness * (self.target(t) - q) - self.damping * v
        if self.grip is not None:
            torque[-1] = -self.grip(t)
        arm.add_joint_force(torque)


class AligningScript:
    """The hand's script as a person follows it while watching the tube: from the start of the
    align phase on, the hand target is shifted (integrating, ``gain`` [1/s]) by the tube's
    horizontal distance from the target hole, seen at the rack's top face ``delay`` [s] ago
    (a person's reaction time). Nothing else of the follower is looked at."""

    def __init__(self, script: WaypointScript, task: TubeTask, rig, t_align: float, t_release: float) -> None:
        self.script, self.task, self.rig = script, task, rig
        self.t_align, self.t_release = t_align, t_release
        self.offset = np.zeros(3)
        self.seen: list[tuple[float, np.ndarray]] = []
        self._last = 0.0

    @property
    def duration(self) -> float:
        return self.script.duration

    def _observe(self, t: float) -> np.ndarray | None:
        pose = tube_pose(self.rig)
        self.seen.append((t, self.task.target_xy() - axis_at_height(pose, self.task.rack_height)))
        while len(self.seen) > 1 and self.seen[1][0] <= t - ALIGN_DELAY:
            self.seen.pop(0)
        return self.seen[0][1] if self.seen[0][0] <= t - ALIGN_DELAY else None

    def at(self, t: float):
        target = self.script.at(t)
        dt, self._last = max(t - self._last, 0.0), t
        if self.t_align <= t < self.t_release:
            error = self._observe(t)
            if error is not None:
                step = np.clip(ALIGN_GAIN * error * dt, -ALIGN_MAX_RATE * dt, ALIGN_MAX_RATE * dt)
                self.offset[:2] += step
        return type(target)(target.position + self.offset, target.rotation, target.gripper)


def key_postures(config: RobotConfig, task: TubeTask, waypoints: Waypoints) -> np.ndarray:
    """Arm joint angles [rad] (K, 7) reaching each waypoint, each seeded by the one before."""
    model = arm_model(config)
    ik = SiteIK.for_arm(model, config)
    seed = home_pose(config)[:-1]
    out = []
    for position, quat in zip(waypoints.positions, waypoints.quaternions):
        rotation = np.zeros(9)
        mujoco.mju_quat2Mat(rotation, quat)
        seed = ik.solve(position - np.asarray(task.base_pos), rotation.reshape(3, 3), seed)
        out.append(seed)
    return np.array(out)


def grip_schedule(waypoints: Waypoints):
    """Closing torque [N·m] of the demonstrator's squeeze as a function of time [s]: eased in over
    the grasp, full while the tube is carried and inserted, eased out over the release."""
    phases = list(waypoints.phases)
    t = waypoints.times
    k_grasp, k_release = phases.index("grasp"), phases.index("release")
    times = [t[k_grasp - 1], t[k_grasp], t[k_release - 1], t[k_release]]
    script = WaypointScript(times, np.zeros((4, 3)), grippers=np.array([0.0, 1.0, 1.0, 0.0]))

    def grip(time: float) -> float:
        return GRIP_TORQUE * float(script.at(time).gripper)

    return grip


def gripper_command(gains: HandGains, finger: np.ndarray) -> np.ndarray:
    """Virtual-hand gripper commands (0 open .. 1 closed) that aim at finger angles [rad]."""
    return np.clip((gains.gripper_open - finger) / (gains.gripper_open - gains.gripper_closed), 0.0, 1.0)


def demonstration_waypoints(config: RobotConfig, task: TubeTask) -> Waypoints:
    """The transfer's key hand poses, from the home pose back to it, relative to the arm's base."""
    position, rotation = home_hand_pose(config)
    home_finger = float(home_pose(config)[-1])
    waypoints = TransferPlan(config, task).waypoints(
        position + np.asarray(task.base_pos), rotation, home_finger
    )
    return waypoints


def demonstration_script(
    config: RobotConfig, task: TubeTask, variation: DemoVariation | None = None
) -> tuple[WaypointScript, Waypoints]:
    """The leader hand's script (positions, orientations, gripper commands) and its waypoints
    (varied by ``variation``, if given)."""
    w = varied_waypoints(demonstration_waypoints(config, task), variation)
    commands = gripper_command(config.virtual_hand, w.fingers)
    # A hand that squeezes a tube closes fully: the tube, not the hand, stops the fingers.
    squeeze = w.fingers <= TransferPlan(config, task).finger_squeeze + 1e-9
    commands[squeeze] = 1.0
    return WaypointScript(w.times, w.positions, w.quaternions, commands), w


def record_demonstration(
    config: RobotConfig,
    store,
    task: TubeTask | None = None,
    progress=None,
    observer=None,
    noise_seed: int | None = None,
    variation: DemoVariation | None = None,
):
    """Record the demonstration by bilateral control into ``store`` as :data:`DEMO_NAME`.

    noise_seed: None (the original: noiseless encoders), or the seed of the task's encoder noise
    on both arms: another take of the same script, as a person never repeats a demonstration to
    the encoder tick. variation (:func:`demo_variation`), if given: the scene, the hand's timing
    and its reach for the tube varied as a person's repeats and a trial's scene are (the
    encoders' noise still seeded by ``noise_seed``). observer(engine), if given, is called with
    the progress (every 0.5 s of the take). Returns (name, summary, verdict, engine). The take
    is recorded in a scratch store first, so only the named recording lands in ``store``.
    """
    from retouch_console.backend.store import RecordingStore

    task = task or load_task()
    script, waypoints = demonstration_script(config, task, variation)
    with tempfile.TemporaryDirectory() as scratch:
        scratch_store = RecordingStore(scratch)
        engine = make_engine(
            config,
            scratch_store,
            ("leader", "follower"),
            scene=task_scene(task, variation.scene_variation() if variation is not None else None),
            seed=noise_seed,
        )
        if noise_seed is not None:
            for arm in engine.arms.values():
                arm.noise_std = task.noise_std if variation is None else variation.noise_std
        watch = TubeWatch(task, engine.rig)
        leader = engine.arms["leader"]
        start = leader.time
        PostureHand(
            leader,
            waypoints.times,
            key_postures(config, task, waypoints),
            POSTURE_STIFFNESS,
            POSTURE_DAMPING,
            lambda: leader.time - start,
            grip_schedule(waypoints),
        )
        phases = list(waypoints.phases)
        aligning = AligningScript(
            script,
            task,
            engine.rig,
            waypoints.times[phases.index("align") - 1],
            waypoints.times[phases.index("release") - 1],
        )

        def report(t: float, total: float) -> None:
            if progress is not None:
                progress(t, total)
            if observer is not None:
                observer(engine)

        summary = record_take(engine, aligning, waypoints.duration, report)
        run_engine(engine, task.settle_seconds)
        if summary.name is None:
            from retouch_console.errors import RecordingError

            raise RecordingError(f"the demonstration was not saved ({summary.safety or 'no take'})")
        recording = scratch_store.load(summary.name)
        verdict = judge_rig(task, engine.rig, watch)
        recording = type(recording)(
            recording.time,
            recording.rate,
            recording.joint_names,
            recording.units,
            recording.command,
            recording.meta.with_(outcome=verdict.outcome),
        )
        name = store.save(recording, DEMO_NAME)
    return name, summary, verdict, engine


def ensure_demo_recording(store, config: RobotConfig | None = None) -> str:
    """The original demonstration's name in ``store``, recording it first if it is missing."""
    if store.exists(DEMO_NAME):
        return DEMO_NAME
    from retouch_console.robot import load_robot

    name, *_ = record_demonstration(config or load_robot(), store)
    return name
