"""Varied takes: what ``record --seed N`` changes, so that N scripted takes differ the way a
person's repeats of one demonstration do (docs/evaluation.md, "Varied takes").

A seed draws one :class:`TakeVariation` within ``[takes]`` of ``tube_transfer.toml``
(:class:`~retouch_console.backend.tasks.task_config.TakeBounds`): the encoders' noise, each
waypoint of the hand's script moved by a few mm, each segment's duration changed by a few %
(the motion's total kept), a pause before the hand moves, and in the tube scene the tube's (and
its rack's) start position. The same seed gives the same take bit for bit; no seed gives the
nominal take. The script's variation is bounded so that the hand's planned joint speeds stay
within the velocity the nominal script is held to (:func:`varied_minimum_seconds`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from retouch_console.backend.plants.virtual_hand import WaypointScript
from retouch_console.backend.runtime.engine import MIN_JERK_PEAK
from retouch_console.backend.runtime.headless import SCRIPTS
from retouch_console.backend.tasks.scene import SceneVariation
from retouch_console.backend.tasks.task_config import TakeBounds
from retouch_console.errors import ConfigError

#: Mixed into a take's seed so its draws never repeat the encoders' noise (seeded seed + k).
_STREAM = 0x7A6B


@dataclass(frozen=True)
class TakeVariation:
    """One seed's take: noise_std [rad] on every simulated encoder; waypoint_offsets (K, 3) [m]
    added to the script's waypoints (zero at the first and last: the take starts and ends at
    the hand's start); segment_factors (K − 1,) each segment's duration factor before the
    durations are scaled back to the motion's length; start_pause [s] before the hand moves;
    tube_offset (x, y) [m] of the tube and its rack (the tube scene)."""

    seed: int
    noise_std: float
    waypoint_offsets: np.ndarray
    segment_factors: np.ndarray
    start_pause: float
    tube_offset: tuple[float, float]

    def scene_variation(self) -> SceneVariation:
        """The tube scene's variation: the tube and its rack moved, frictions as nominal."""
        return SceneVariation(self.tube_offset, 1.0)

    def describe(self, scene: str = "desk") -> str:
        """One line: what this seed changed (scene: the scene's name; only the tube scene moves)."""
        moved = float(np.abs(self.waypoint_offsets).max()) if self.waypoint_offsets.size else 0.0
        factors = self.segment_factors
        timing = f"×{factors.min():.3f}..×{factors.max():.3f}" if factors.size else "none"
        line = (
            f"seed {self.seed}: encoder noise {self.noise_std * 1e3:g} mrad, start pause"
            f" {self.start_pause:.3f} s, waypoints moved ≤ {moved * 1e3:.2f} mm, segment times {timing}"
        )
        if scene == "tube":
            x, y = self.tube_offset
            line += f", tube and rack moved ({x * 1e3:+.2f}, {y * 1e3:+.2f}) mm"
        return line


def draw_variation(seed: int, bounds: TakeBounds, waypoints: int) -> TakeVariation:
    """The variation of seed ``seed`` for a script of ``waypoints`` waypoints: every draw
    uniform within ``bounds``, in a fixed order (the same seed, the same take)."""
    if waypoints < 2:
        raise ConfigError("a varied take needs a script of at least two waypoints")
    rng = np.random.default_rng([_STREAM, int(seed)])
    offsets = rng.uniform(-bounds.waypoint_jitter, bounds.waypoint_jitter, (waypoints, 3))
    offsets[[0, -1]] = 0.0
    factors = 1.0 + rng.uniform(-bounds.timing_jitter, bounds.timing_jitter, waypoints - 1)
    pause = float(rng.uniform(0.0, bounds.start_pause))
    tube = rng.uniform(-bounds.tube_offset, bounds.tube_offset, 2)
    tube_xy = (float(tube[0]), float(tube[1]))
    return TakeVariation(int(seed), bounds.noise_std, offsets, factors, pause, tube_xy)


def _durations(shares: np.ndarray, factors: np.ndarray, motion: float) -> np.ndarray:
    """Segment durations [s]: the nominal shares × factors, scaled to ``motion`` [s] in all."""
    d = shares * factors
    return d / d.sum() * motion


def planned_peaks(durations: np.ndarray, steps: np.ndarray, jacobian: np.ndarray) -> np.ndarray:
    """Each segment's peak planned joint speed [rad/s] (segments, n): a minimum-jerk blend of the
    hand by ``steps`` (segments, 3) [m] over ``durations`` [s], mapped to joints by the start
    pose's ``jacobian`` (3, n) pseudo-inverse (as ``script_minimum_seconds`` does)."""
    inverse = np.linalg.pinv(np.asarray(jacobian, dtype=float))
    return MIN_JERK_PEAK * np.abs(steps @ inverse.T) / durations[:, None]


def varied_minimum_seconds(
    name: str, jacobian: np.ndarray, velocity_limit: np.ndarray, bounds: TakeBounds
) -> float:
    """The shortest take [s] in which script ``name`` stays within ``velocity_limit`` (n,)
    [rad/s] for every seed: the longest start pause, each waypoint moved by the jitter against
    the step (a segment's ends moved apart by twice it, once for the first and last), and the
    segment shortened as far as the timing jitter can (itself × (1 − τ), all others × (1 + τ))."""
    fractions, offsets, _ = SCRIPTS[name]
    shares = np.diff(np.asarray(fractions, dtype=float))
    inverse = np.linalg.pinv(np.asarray(jacobian, dtype=float))  # (n, 3)
    moved = np.full(len(shares), 2.0 * bounds.waypoint_jitter)
    moved[[0, -1]] = bounds.waypoint_jitter if len(shares) > 1 else 0.0
    # |P·(Δ + e)| ≤ |P·Δ| + Σ_axis |P| · max|e| per joint
    nominal = np.abs(np.diff(np.asarray(offsets, dtype=float), axis=0) @ inverse.T)
    worst_steps = nominal + moved[:, None] * np.abs(inverse).sum(axis=1)[None, :]
    tau = bounds.timing_jitter
    least_share = shares * (1 - tau) / (shares * (1 - tau) + (1 - shares) * (1 + tau))
    needed = MIN_JERK_PEAK * worst_steps / least_share[:, None] / np.asarray(velocity_limit, dtype=float)
    return bounds.start_pause + (float(needed.max()) if needed.size else 0.0)


def varied_script(
    name: str,
    start: np.ndarray,
    seconds: float,
    variation: TakeVariation,
    *,
    jacobian: np.ndarray,
    velocity_limit: np.ndarray,
    bounds: TakeBounds,
) -> WaypointScript:
    """Built-in script ``name`` from the hand's ``start`` [m], ``seconds`` long, varied by
    ``variation``: it waits its start pause, then moves through its jittered waypoints in
    re-shared segment times, ending at the start at ``seconds``. Refused (ConfigError) when
    ``seconds`` is shorter than the worst case of ``bounds`` allows
    (:func:`varied_minimum_seconds`), so no seed is ever refused where another is not."""
    if name not in SCRIPTS:
        raise ConfigError(f"unknown hand script '{name}' (known: {', '.join(SCRIPTS)})")
    shortest = varied_minimum_seconds(name, jacobian, velocity_limit, bounds)
    if not seconds >= shortest:
        at_least = np.ceil(shortest * 10) / 10
        raise ConfigError(
            f"--seconds {seconds:g}: a varied '{name}' take (--seed) needs at least {at_least:.1f} s"
            f" to keep every joint within {float(np.min(velocity_limit)):.2f} rad/s"
        )
    fractions, offsets, grippers = SCRIPTS[name]
    positions = np.asarray(start, dtype=float) + np.asarray(offsets, dtype=float) + variation.waypoint_offsets
    shares = np.diff(np.asarray(fractions, dtype=float))
    durations = _durations(shares, variation.segment_factors, seconds - variation.start_pause)
    times = variation.start_pause + np.concatenate([[0.0], np.cumsum(durations)])
    times[-1] = seconds  # the sum's rounding: the take ends where it was asked to
    peaks = planned_peaks(durations, np.diff(positions, axis=0), jacobian)
    if (peaks > np.asarray(velocity_limit, dtype=float)[None, :] + 1e-12).any():  # the bound above holds
        raise ConfigError(f"seed {variation.seed}: the varied '{name}' script exceeds the planned velocity")
    return WaypointScript(times, positions, grippers=np.array(grippers, dtype=float))


def varied_scene(name: str, variation: TakeVariation | None):
    """The builder of scene ``name`` for a take varied by ``variation`` (None: the nominal
    scene): the tube scene with its tube and rack moved; the desk has nothing loose to move."""
    from retouch_console.backend.tasks.scenes import scene_named, task_scene
    from retouch_console.backend.tasks.task_config import load_task

    builder = scene_named(name)
    if variation is None or name != "tube":
        return builder
    return task_scene(load_task(), variation.scene_variation())


def vary_encoders(engine, variation: TakeVariation | None) -> None:
    """Give every simulated arm of ``engine`` the variation's encoder noise (its generator is
    seeded by the engine's seed; a real arm's encoders are what they are)."""
    if variation is None:
        return
    for arm in engine.arms.values():
        if getattr(arm, "simulated", False):
            arm.noise_std = variation.noise_std
