"""A scripted person at the editor during ReTouch.

What the person sees (nothing else of the simulation is read): the tube's pose in the follower's
scene (where its axis crosses the rack's top face, how high its bottom is, how it leans), the
target hole on the desk, and the force bars (the follower's reaction torques as the console shows
them). Everything seen is seen ``reaction_delay`` late. What the person does:

- turns the editor's hand to set a tube seen leaning in the fingers upright (it tilts ≈ 4° when a
  ×3 copy snatches it out of rack A), adjusting while the tube is clear above the rack and then
  holding the turn through the insertion (bounded by ``max_torque``);
- once the tube comes near the target hole, pushes the editor's hand horizontally towards putting
  the tube over the hole (proportional to the miss extrapolated over the delay, growing while the
  miss persists), and holds it up while it nears the mouth unaligned or the bars show it pressing
  beside the hole;
- once the tube's bottom is in the hole, stops pushing sideways (the hole guides it) and presses
  it home until it is seated;
- the deliberate push is bounded by ``max_force``. Apart from it, the hand holding the editor
  resists being swung sideways while the tube is near the target (a held hand's damping, felt at
  once rather than seen, bounded by ``hand_max_force``).

Numbers: ``[editor_operator]`` of the task file. Forces [N], torques [N·m], lengths [m], times [s].
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

import numpy as np

from retouch_console.backend.tasks.detector import axis_at_height, bottom_height
from retouch_console.backend.tasks.task_config import TASK_FILE, TubeTask
from retouch_console.errors import ConfigError
from retouch_console.robot.config import read_toml


@dataclass(frozen=True)
class OperatorConfig:
    """See ``[editor_operator]`` in the task file."""

    reaction_delay: float
    max_force: float
    gain: float
    integral_gain: float
    smoothing: float
    hand_damping: float
    hand_max_force: float
    steady_radius: float
    active_radius: float
    lift_force: float
    seat_force: float
    press_torque: float
    aligned: float
    hold_height: float
    upright_gain: float
    upright_integral_gain: float
    max_torque: float

    @classmethod
    def load(cls, raw: dict | None = None) -> OperatorConfig:
        table = (raw if raw is not None else read_toml(TASK_FILE)).get("editor_operator")
        if not isinstance(table, dict):
            raise ConfigError(f"{TASK_FILE}: lacks the [editor_operator] table")
        try:
            config = cls(**{k: float(table[k]) for k in cls.__dataclass_fields__})
        except (KeyError, TypeError, ValueError) as exc:
            raise ConfigError(f"{TASK_FILE}: [editor_operator] needs numbers ({exc})") from None
        if config.reaction_delay < 0.15 or config.max_force <= 0:
            raise ConfigError(f"{TASK_FILE}: [editor_operator] needs reaction_delay >= 0.15 s, max_force > 0")
        return config


@dataclass(frozen=True)
class Sight:
    """One glance: time [s], the tube's miss (x, y) [m] at the rack's top face (target − tube),
    its bottom's height [m], the largest force bar of joints 2–4 [N·m], and its lean (3,): the
    axis (upper end) × vertical, a rotation axis of length sin(tilt) that would set it upright."""

    time: float
    miss: np.ndarray
    bottom: float
    press: float
    lean: np.ndarray = field(default_factory=lambda: np.zeros(3))


class EditorOperator:
    """Pushes the editor's hand (a hook on the editor arm) from what it saw ``reaction_delay`` ago.

    look(): a callable returning (tube pose, the follower's reaction torques) now: the two things
    a person at the console sees. clock(): the time [s].
    """

    def __init__(self, task: TubeTask, editor_arm, look, clock, config: OperatorConfig | None = None):
        self.task, self.look, self.clock = task, look, clock
        self.config = config or OperatorConfig.load()
        self.seen: deque[Sight] = deque()
        self.integral = np.zeros(2)
        self.force = np.zeros(3)  # on the editor's hand now [N]: the push and the hand's resistance
        self.torque = np.zeros(3)  # the turn on the editor's hand now [N·m]
        self.lean_integral = np.zeros(3)
        self.pushing = np.zeros(3)
        self.active = False
        self._last = None
        editor_arm.add_hook(self._push)

    def glance(self) -> Sight:
        """What the person sees now."""
        pose, reaction = self.look()
        bottom = bottom_height(self.task, pose)
        miss = self.task.target_xy() - axis_at_height(pose, self.task.rack_height)
        press = float(np.max(np.abs(np.asarray(reaction)[1:4])))
        axis = pose.axis / np.linalg.norm(pose.axis)
        up = axis if axis[2] >= 0 else -axis
        return Sight(self.clock(), miss, bottom, press, np.cross(up, (0.0, 0.0, 1.0)))

    def recalled(self, now: float) -> Sight | None:
        """The latest sight at least ``reaction_delay`` old (what the person reacts to now)."""
        while len(self.seen) > 2 and self.seen[0].time < now - self.config.reaction_delay - 0.2:
            self.seen.popleft()
        old = [s for s in self.seen if s.time <= now - self.config.reaction_delay]
        return old[-1] if old else None

    def motion(self, now: float) -> np.ndarray:
        """The miss' rate [m/s] (2,) as seen: over the last 0.1 s of what was seen (delayed too)."""
        sights = [s for s in self.seen if s.time <= now - self.config.reaction_delay]
        if len(sights) < 2:
            return np.zeros(2)
        newest = sights[-1]
        older = next((s for s in reversed(sights) if s.time <= newest.time - 0.1), sights[0])
        span = newest.time - older.time
        return (newest.miss - older.miss) / span if span > 0 else np.zeros(2)

    def decide(self, sight: Sight, dt: float, rate: np.ndarray | None = None) -> np.ndarray:
        """The push [N] (3,) for what was seen (and how the miss was changing, ``rate`` [m/s]); a
        person anticipates: the miss is extrapolated over the reaction delay."""
        c = self.config
        rate = np.zeros(2) if rate is None else rate
        distance = float(np.linalg.norm(sight.miss))
        near = distance < c.active_radius
        seated = sight.bottom < self.task.seat_height
        self.active = near and not seated
        if not self.active:
            self.integral *= 0.0
            return np.zeros(3)
        if sight.bottom < self.task.rack_height:  # in the hole: the hole guides it; press it home
            self.integral *= 0.0
            return np.array([0.0, 0.0, -c.seat_force])
        expected = sight.miss + rate * c.reaction_delay
        self.integral += expected * dt
        horizontal = c.gain * expected + c.integral_gain * self.integral
        norm = float(np.linalg.norm(horizontal))
        if norm > c.max_force:
            horizontal *= c.max_force / norm
            self.integral *= 0.98  # a person stops pushing harder at the limit
        # Hold it up while it presses beside the hole, or while it nears the mouth unaligned.
        nearing = sight.bottom < self.task.rack_height + c.hold_height
        lift = c.lift_force if distance > c.aligned and (sight.press > c.press_torque or nearing) else 0.0
        force = np.array([horizontal[0], horizontal[1], lift])
        norm = float(np.linalg.norm(force))
        return force if norm <= c.max_force else force * (c.max_force / norm)

    def upright(self, sight: Sight, dt: float) -> np.ndarray:
        """The turn [N·m] (3,) of the editor's hand that sets a tube seen leaning in the fingers
        upright: a push that grows while the lean persists (proportional + integral on the seen
        lean), adjusted while the tube is clear above the rack and then held as it is (a person
        keeps the wrist turned while inserting). Bounded by ``max_torque``."""
        c = self.config
        if sight.bottom < self.task.seat_height:
            self.lean_integral *= 0.0
            return np.zeros(3)
        clear = sight.bottom > self.task.rack_height + c.hold_height
        if clear:
            self.lean_integral += sight.lean * dt
        torque = c.upright_integral_gain * self.lean_integral
        if clear:
            torque = torque + c.upright_gain * sight.lean
        norm = float(np.linalg.norm(torque))
        if norm > c.max_torque:
            torque *= c.max_torque / norm
            if clear:
                self.lean_integral -= sight.lean * dt  # at the limit a person stops turning harder
        return torque

    def steadying(self, arm, sight: Sight | None) -> np.ndarray:
        """The holding hand's own damping [N] (3,): it resists the editor hand's velocity (felt,
        not seen: a hand's passive impedance acts at once) while the tube is near the target."""
        if sight is None or float(np.linalg.norm(sight.miss)) > self.config.steady_radius:
            return np.zeros(3)
        if sight.bottom < self.task.seat_height:
            return np.zeros(3)
        linear, _ = arm.hand_velocity()
        resist = -self.config.hand_damping * np.array([linear[0], linear[1], 0.0])  # sideways swing only
        norm = float(np.linalg.norm(resist))
        bound = self.config.hand_max_force
        return resist if norm <= bound else resist * (bound / norm)

    def _push(self, arm) -> None:
        now = self.clock()
        self.seen.append(self.glance())
        dt = 0.0 if self._last is None else max(now - self._last, 0.0)
        self._last = now
        sight = self.recalled(now)
        goal = np.zeros(3) if sight is None else self.decide(sight, dt, self.motion(now))
        turn = np.zeros(3) if sight is None else self.upright(sight, dt)
        blend = 1.0 if self.config.smoothing <= 0 else min(1.0, dt / self.config.smoothing)
        self.pushing = self.pushing + blend * (goal - self.pushing)
        self.torque = self.torque + blend * (turn - self.torque)
        # the deliberate push is bounded by max_force (in decide); the held hand's resistance apart
        self.force = self.pushing + self.steadying(arm, sight)
        if self.force.any() or self.torque.any():
            arm.add_hand_wrench(self.force, self.torque)
