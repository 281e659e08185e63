"""Identification of a plant profile: excite the plant by unilateral control, fit by least squares.

The paper identified its nominal model "using unilateral control to collect data and calculate
inverse dynamics". Here, per joint i, the applied torque is regressed on

    τ_i = J_i(θ) θ̈_i + D_i θ̇_i + F_c,i tanh(θ̇_i / v_c) + g_i(θ)

with J_i(θ) the paper's J1..J3 terms (free coefficients) and constants J4..Jn, viscous D and
Coulomb F_c friction (an extension), and g(θ) the rigid-body gravity of the chain
(:class:`ChainGravity`, an extension that contains the paper's g2..g4 and adds the wrist terms
g5..g7); the gravity parameters are shared by all joints, so all joints are fitted together.
Velocities and accelerations come from the recorded (quantized) angles by a zero-phase
Savitzky–Golay filter, evaluated at the middle of each tick, where the held torque acted.

Sign convention of the paper's g2..g4 (checked against MuJoCo's gravity torques at random poses
by :func:`paper_gravity_mapping`; see ``docs/control.md``): the paper's formulas fit our arm
(≈ 0.03 N·m rms) only with θ4_paper = θ4 + π (the paper's J2 = … − 2 c4 l2 m4 cos θ4 is smallest
at θ4 = 0, i.e. its zero is the folded elbow, while ours is the straight arm) and consistent
direction flips (for example joint 2 reversed: θ2_paper = −θ2, τ2 = −τ2_paper); even then the
fitted A = g(c2 m2 + m4 l24) and B = g m4 c4 come out both *negative* (A ≈ −2.34, B ≈ −1.28 N·m
against the paper's +1.10, +1.27): in our convention the paper's g is the torque gravity exerts,
not the torque that holds the arm. The identified profile does not depend on this: its
coefficients are free and its gravity is the chain's own.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from retouch_console.backend.control.nominal import (
    N_GRAVITY_PAPER,
    ChainGravity,
    NominalModel,
    chain_regressor,
    inertia_features,
)
from retouch_console.backend.control.params import ControlParams
from retouch_console.backend.control.trajectory import ease
from retouch_console.backend.control.unilateral import UnilateralController
from retouch_console.backend.plants.base import Plant
from retouch_console.backend.plants.sim_arm import SimArm
from retouch_console.errors import RefusedError
from retouch_console.robot.config import RobotConfig

COULOMB_VELOCITY = 0.02  # rad/s, width of the tanh that smooths sign(θ̇)


def chain_joint_count(config: RobotConfig) -> int:
    """How many controlled joints form the serial chain that carries gravity: those up to the one
    that moves the hand link (the gripper's fingers ride on the hand's frame)."""
    for i, joint in enumerate(config.joints):
        if joint.child == config.hand_link:
            return i + 1
    raise RefusedError(f"no controlled joint moves the hand link '{config.hand_link}'")


@dataclass
class Excitation:
    """A unilateral-control run: angle [rad] as read and torque [N·m] applied, (N, n); period [s]."""

    angle: np.ndarray
    torque: np.ndarray
    period: float


# ------------------------------------------------------------------------------ excitation


def excitation_trajectory(
    config: RobotConfig,
    duration: float,
    period: float,
    *,
    seed: int = 0,
    margin: float = math.radians(12),
    band: tuple[float, float] = (0.03, 0.15),
    dither: tuple[int, float, float] | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A multi-sine per joint inside its limits (less ``margin`` [rad]) in ``band`` [Hz]: slow, so
    that the inertial coupling the diagonal model leaves out stays small against gravity.

    dither: (joint index, frequency [Hz], amplitude [rad]) adds a fast sinusoid on one joint, whose
    acceleration then dominates: its own inertia is seen without the others' coupling.

    Returns angle [rad], velocity [rad/s], acceleration [rad/s²], (N, n) each.
    """
    rng = np.random.default_rng(seed)
    n = config.n_joints
    low, high = config.lower + margin, config.upper - margin
    centre, span = 0.5 * (low + high), 0.5 * (high - low)
    t = np.arange(int(round(duration / period)))[:, None] * period
    angle, velocity, acceleration = np.zeros((len(t), n)), np.zeros((len(t), n)), np.zeros((len(t), n))
    for j in range(n):
        freqs = rng.uniform(band[0], band[1], 3) * 2 * math.pi
        phases = rng.uniform(0, 2 * math.pi, 3)
        weights = rng.uniform(0.5, 1.0, 3)
        weights /= weights.sum()
        arg = t[:, 0:1] * freqs + phases
        angle[:, j] = centre[j] + span[j] * (weights * np.sin(arg)).sum(axis=1)
        velocity[:, j] = span[j] * (weights * freqs * np.cos(arg)).sum(axis=1)
        acceleration[:, j] = -span[j] * (weights * freqs**2 * np.sin(arg)).sum(axis=1)
    if dither is not None:
        j, frequency, amplitude = dither
        w = 2 * math.pi * frequency
        angle[:, j] += amplitude * np.sin(w * t[:, 0])
        velocity[:, j] += amplitude * w * np.cos(w * t[:, 0])
        acceleration[:, j] -= amplitude * w * w * np.sin(w * t[:, 0])
    return angle, velocity, acceleration


def run_excitation(
    plant: Plant,
    params: ControlParams,
    trajectory: tuple[np.ndarray, np.ndarray, np.ndarray],
    ease_seconds: float = 2.0,
) -> Excitation:
    """Ease the plant to the trajectory's start, then track it by unilateral control, recording
    the angles read and the torques applied (the ease is not recorded)."""
    controller = UnilateralController(params, "unit")
    first = plant.read()
    controller.reset({"unit": first})
    path = ease(first.angle, trajectory[0][0], ease_seconds, params.period)
    for k in range(len(path[0])):
        controller.set_target(path[0][k], path[1][k], path[2][k])
        plant.apply(controller.step({"unit": plant.read()}).torque_ref["unit"])
    angle, velocity, acceleration = trajectory
    angles, torques = np.empty_like(angle), np.empty_like(angle)
    for k in range(len(angle)):
        reading = plant.read()
        controller.set_target(angle[k], velocity[k], acceleration[k])
        result = controller.step({"unit": reading})
        if result.fault is not None:
            raise RefusedError(f"excitation stopped: {result.fault}")
        plant.apply(result.torque_ref["unit"])
        angles[k], torques[k] = reading.angle, result.torque_ref["unit"]
    return Excitation(angles, torques, params.period)


# ------------------------------------------------------------------------------ signals


def savitzky_golay(window: int, order: int, period: float) -> np.ndarray:
    """Kernels (3, window) of the value, first and second derivative at the window's centre.

    An even ``window`` is centred between two samples (the middle of a tick).
    """
    x = (np.arange(window) - (window - 1) / 2) * period
    pinv = np.linalg.pinv(np.vander(x, order + 1, increasing=True))  # rows: polynomial coefficients
    return np.stack([pinv[0], pinv[1], 2 * pinv[2]])


def derivatives(angle: np.ndarray, period: float, window: int = 40, order: int = 3):
    """Smoothed angle, velocity, acceleration at the middle of each tick (t_k + T/2).

    A Savitzky–Golay fit over an even ``window`` of samples centred on the tick's middle. Returns
    (angle, velocity, acceleration, index): index are the ticks k whose torque, held over
    [t_k, t_k+1], goes with each row.
    """
    if window % 2:
        window += 1
    kernels = savitzky_golay(window, order, period)
    out = [
        np.stack([np.convolve(angle[:, j], kernel[::-1], mode="valid") for j in range(angle.shape[1])], 1)
        for kernel in kernels
    ]
    index = np.arange(len(out[0])) + window // 2 - 1
    return out[0], out[1], out[2], index


# ------------------------------------------------------------------------------ regressors


# The regressors of the nominal model's structure (J's terms, the chain gravity per unit mass
# moment) are the model's own kernels: retouch_console.backend.control.nominal.


# ------------------------------------------------------------------------------ the fit


@dataclass
class Fit:
    """An identified model and how well it explains the excitation: residual rms [N·m] (n,)."""

    model: NominalModel
    residual_rms: np.ndarray
    samples: int


def _signals(runs: list[Excitation], stride: int) -> list[np.ndarray]:
    """Angle, velocity, acceleration and torque at mid-tick of every run, concatenated."""
    parts = []
    for data in runs:
        angle, velocity, acceleration, index = derivatives(data.angle, data.period)
        parts.append(
            (angle[::stride], velocity[::stride], acceleration[::stride], data.torque[index[::stride]])
        )
    return [np.concatenate([p[k] for p in parts]) for k in range(4)]


def _least_squares(
    config: RobotConfig, runs: list[Excitation], stride: int, gravity: ChainGravity | None
) -> tuple[np.ndarray | None, list[np.ndarray], np.ndarray, np.ndarray, int]:
    """One least-squares fit on ``runs``. With ``gravity`` given it is held fixed (its torques are
    subtracted) and only inertia and friction are fitted. Returns (chain moments or None,
    inertia coefficients per joint, friction (n, 2), residual rms (n,), samples)."""
    n = config.n_joints
    angle, velocity, acceleration, torque = _signals(runs, stride)
    index = np.arange(len(angle))
    count = len(index)
    chain_joints = chain_joint_count(config)
    axes, signs = ChainGravity.principal_axes(config, chain_joints)
    if gravity is None:
        gravity_cols = chain_regressor(axes, signs, angle[:, :chain_joints], config.control.gravity)
        n_gravity = gravity_cols.shape[2]
    else:
        torque[:, :chain_joints] -= np.array([gravity.torques(q) for q in angle[:, :chain_joints]])
        n_gravity = 0
    features = inertia_features(angle)
    sizes = [f.shape[1] for f in features]
    offsets = np.cumsum([n_gravity] + sizes + [2] * n)  # column blocks: gravity, inertia per joint, friction
    blocks = []
    for i in range(n):
        x = np.zeros((count, int(offsets[-1])))
        if n_gravity and i < chain_joints:
            x[:, :n_gravity] = gravity_cols[:, i, :]
        x[:, offsets[i] : offsets[i] + sizes[i]] = features[i] * acceleration[:, i : i + 1]
        f = offsets[n + i]
        x[:, f] = velocity[:, i]
        x[:, f + 1] = np.tanh(velocity[:, i] / COULOMB_VELOCITY)
        blocks.append(x)
    x_all, y_all = np.vstack(blocks), torque.T.reshape(-1)
    scale = np.maximum(np.abs(x_all).max(axis=0), 1e-12)  # column scaling for conditioning
    theta, *_ = np.linalg.lstsq(x_all / scale, y_all, rcond=1e-10)
    theta = theta / scale
    residual = (y_all - x_all @ theta).reshape(n, count)
    moments = theta[:n_gravity].reshape(chain_joints, 3) if n_gravity else None
    coeff = [theta[offsets[i] : offsets[i] + sizes[i]] for i in range(n)]
    friction = np.array([theta[offsets[n + i] : offsets[n + i] + 2] for i in range(n)])
    return moments, coeff, friction, np.sqrt((residual**2).mean(axis=1)), count


def fit_profile(
    config: RobotConfig,
    data: Excitation,
    name: str = "sim",
    stride: int = 5,
    dithered: list[Excitation] | None = None,
) -> Fit:
    """Least squares of the extended structure on excitation runs (see the module docstring).

    data: a slow run; everything is fitted on it, and its gravity is kept. dithered: optional
    runs, one per joint i, with a fast dither on joint i (:func:`excitation_trajectory`); joint
    i's inertia and friction are fitted again on its run with the gravity held fixed. Slow motion
    pins gravity down; the dither shows each joint's own inertia, which the coupling torques of
    simultaneous fast motions would bias (the controller reacts to them). stride: use every
    stride-th tick (the smoothing window makes neighbours nearly redundant).
    """
    n = config.n_joints
    axes, signs = ChainGravity.principal_axes(config, chain_joint_count(config))
    moments, coeff, friction, residual, count = _least_squares(config, [data], stride, None)
    chain = ChainGravity(axes, signs, moments, config.control.gravity)
    if dithered is not None:
        if len(dithered) != n:
            raise RefusedError(f"identification needs one dithered run per joint ({n}), not {len(dithered)}")
        friction = friction.copy()
        for i, run in enumerate(dithered):
            _, c_i, f_i, _, _ = _least_squares(config, [data, run], stride, chain)  # data: pose coverage
            coeff[i], friction[i] = c_i[i], f_i[i]
    model = NominalModel(
        name=name,
        structure="extended",
        sign=np.ones(n),
        j1=coeff[0],
        j2=coeff[1],
        j3=coeff[2],
        j_const=np.array([c[0] for c in coeff[3:]]),
        floor=config.control.inertia_floor,
        viscous=friction[:, 0],
        coulomb=friction[:, 1],
        coulomb_velocity=COULOMB_VELOCITY,
        gravity_paper=np.zeros(N_GRAVITY_PAPER),
        chain=chain,
    )
    # Poses the excitation barely visited can get a near-zero J from the free coefficients: keep
    # each J_i at least half the 5th percentile of what it was over the excitation's own poses.
    seen = np.array([model.inertia(q) for q in data.angle[:: 10 * stride]])
    floor = 0.5 * np.percentile(seen, 5, axis=0)
    model = dataclasses.replace(model, joint_floor=np.maximum(floor, config.control.inertia_floor))
    return Fit(model, residual, count)


# ------------------------------------------------------------------------------ checks


def random_poses(config: RobotConfig, count: int, seed: int = 1) -> np.ndarray:
    """Uniformly random poses within the joint limits [rad], (count, n)."""
    return np.random.default_rng(seed).uniform(config.lower, config.upper, (count, config.n_joints))


def paper_gravity_mapping(angle: np.ndarray, torque: np.ndarray, gravity_terms=(1, 2, 3)):
    """Fit the paper's g2..g4 (A sin θ2 + B(…), two coefficients) to gravity torques (N, n) of a
    plant, for every direction flip of joints 2..4 and an offset 0 or π on θ4.

    Returns a list of (worst rms [N·m], flips (3,), θ4 offset [rad], (A, B) [N·m], rms (3,)),
    best first. Flips map θ_paper = σ θ and τ = σ τ_paper per joint.
    """
    j2, j3, j4 = gravity_terms
    y = np.concatenate([torque[:, j2], torque[:, j3], torque[:, j4]])
    out = []
    for flips in itertools.product([1, -1], repeat=3):
        for offset in (0.0, math.pi):
            t2, t3, t4 = flips[0] * angle[:, j2], flips[1] * angle[:, j3], flips[2] * angle[:, j4] + offset
            s2, c2, s3, c3, s4, c4 = np.sin(t2), np.cos(t2), np.sin(t3), np.cos(t3), np.sin(t4), np.cos(t4)
            x = np.vstack(
                [
                    flips[0] * np.stack([s2, s4 * c2 * c3 - c4 * s2], 1),
                    flips[1] * np.stack([np.zeros_like(s2), -s2 * s3 * s4], 1),
                    flips[2] * np.stack([np.zeros_like(s2), s2 * c3 * c4 - s4 * c2], 1),
                ]
            )
            coef, *_ = np.linalg.lstsq(x, y, rcond=None)
            rms = np.sqrt(((y - x @ coef).reshape(3, -1) ** 2).mean(axis=1))
            out.append((float(rms.max()), flips, offset, tuple(coef), rms))
    out.sort(key=lambda item: item[0])
    return out


class RfobTrace(NamedTuple):
    """A free arm's reaction force observer over a slow move (:func:`rfob_trace`): time [s]
    (N,) and readings [N·m] (N, n)."""

    time: np.ndarray
    readings: np.ndarray

    @property
    def rms(self) -> np.ndarray:
        """The reading [N·m rms] (n,) per joint: nothing touches the arm, so an honest observer
        reads ≈ 0."""
        return np.sqrt((self.readings**2).mean(axis=0))


def rfob_trace(
    config: RobotConfig,
    model: NominalModel,
    frequency: float,
    amplitude: float = 0.3,
    cycles: float = 1.0,
    plant: Plant | None = None,
) -> RfobTrace:
    """The RFOB of a free arm moved slowly by the unilateral controller (its ``rms`` per joint
    is the observer's honesty).

    Every joint swings ``amplitude`` [rad] at ``frequency`` [Hz] about the middle of its range
    (the simulated arm, encoder-quantized angles, unless ``plant`` is given) for ``cycles``
    periods; nothing touches the arm. The first second is skipped.
    """
    params = ControlParams.from_config(config, model)
    arm = plant if plant is not None else SimArm(config)
    centre = 0.5 * (config.lower + config.upper)
    if plant is None:
        arm.set_angles(centre)
    controller = UnilateralController(params, "unit")
    controller.reset({"unit": arm.read()})
    w = 2 * math.pi * frequency
    ticks = int(round(cycles / frequency / params.period))
    skip = int(round(1.0 / params.period))
    readings = []
    for k in range(ticks + skip):
        t = k * params.period
        controller.set_target(
            centre + amplitude * np.sin(w * t),
            amplitude * w * np.cos(w * t),
            -amplitude * w * w * np.sin(w * t),
        )
        result = controller.step({"unit": arm.read()})
        arm.apply(result.torque_ref["unit"])
        if k >= skip:
            readings.append(result.responses["unit"].reaction_torque)
    return RfobTrace((np.arange(ticks) + skip) * params.period, np.array(readings))
