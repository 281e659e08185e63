"""The controller tick compiled with numba: observers, nominal model, law and clamp in one call.

A tick of the numpy path (:mod:`.observer_bank`, the laws) is a few dozen numpy calls on 8-element
arrays, each ≈ 0.3–0.5 µs of interpreter and dispatch overhead for a few nanoseconds of
arithmetic. :func:`tick` does the same arithmetic, in the same order, in one compiled call over
explicit preallocated arrays: the pseudo-differentiator, J_n(θ) and g(θ) of the nominal model
(the trigonometric terms of the paper's J1..J3 and g2..g4, and the chain gravity), the DOB, the
filtered RFOB, the law of the controller (bilateral, motion copying, ReTouch, unilateral) and the
clamp. The numpy path stays the reference (``tests/control/test_reference_ticks.py`` runs both).

Used when numba imports and ``RETOUCH_NO_JIT`` is unset or ``0`` (:func:`enabled`). Compiled code
is cached on disk next to this module (or in ``NUMBA_CACHE_DIR``); where neither is writable the
kernel is compiled in memory once per process instead (see :func:`_compile`).

Array layouts (n joints, m driven units; every block is m rows of n):

- ``state`` (9m, n), persistent: blocks ANGLE [rad], VELOCITY [rad/s], DOB (low-pass state
  [N·m]), APPLIED (τ_ref of the last period [N·m]), MODELLED (low-passed friction + gravity
  [N·m]), INERTIA [kg·m²], GRAVITY [N·m], DISTURBANCE [N·m], REACTION [N·m].
- ``inputs`` (m + e, n): the driven units' angles [rad], then e extra rows: a recorded leader's
  angle, velocity, reaction torque (copy, ReTouch) or the target's angle, velocity, acceleration
  (unilateral).
- ``const`` (CONST_ROWS, n): per-joint constants (poles, gains, friction, clamp bounds).
- ``model`` (``model_offsets(n)["size"]``,): the nominal model's coefficients; ``chain`` (k, 5):
  per chain joint axis index, axis sign, first mass moment w (x, y, z) [kg·m].
- ``out`` (4m, n), new every tick: torque [N·m], angle, velocity, reaction (m rows each); ReTouch
  adds 3 rows, the command values θ_cmd, θ̇_cmd, τ_cmd (the other laws' are Python's arrays).
"""

from __future__ import annotations

import math
import os
import warnings

import numpy as np

from retouch_console.backend.control.filters import lowpass_pole
from retouch_console.backend.control.nominal import NominalModel
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.observers import feed_gain
from retouch_console.backend.control.params import ControlParams

try:  # optional at run time: without it the numpy path runs
    import numba
except ImportError:  # pragma: no cover - numba is a dependency; this keeps a broken install running
    numba = None

#: Set to 1 to run the numpy path (tests run both; a debugging aid).
ENV_SWITCH = "RETOUCH_NO_JIT"

# Controller laws (the kernel's ``kind``).
BILATERAL, COPY, RETOUCH, UNILATERAL = 0, 1, 2, 3

# Blocks of ``state``.
ANGLE, VELOCITY, DOB, APPLIED, MODELLED, INERTIA, GRAVITY, DISTURBANCE, REACTION = range(9)
STATE_BLOCKS = 9

# Rows of ``const``.
(
    POLE,
    REST,
    VELOCITY_POLE,
    VELOCITY_REST_OVER_PERIOD,
    GAIN,
    VISCOUS,
    COULOMB,
    KP,
    KD,
    KP_HALF,
    KD_HALF,
    KF,
    LOWER,
    UPPER,
) = range(14)
CONST_ROWS = 14

# Kernel status.
OK, BAD_INPUT, BAD_TORQUE = 0, 1, 2


def enabled() -> bool:
    """True when the compiled tick is used: numba imports and ``RETOUCH_NO_JIT`` is unset/0."""
    return numba is not None and os.environ.get(ENV_SWITCH, "0") in ("", "0")


def _jit(function):
    """``numba.njit(cache=True)``, or an in-memory compile where no cache folder is writable (a
    read-only install without a writable home or NUMBA_CACHE_DIR); the plain function without numba."""
    if numba is None:
        return function
    try:
        return numba.njit(cache=True)(function)
    except RuntimeError:  # "cannot cache function ...: no locator available"
        return numba.njit(function)


# ---------------------------------------------------------------------- packing (Python, once)


def model_offsets(n: int) -> dict[str, int]:
    """Offsets into the model vector for n joints (see :func:`pack_model`)."""
    sizes = (("sign", n), ("j1", 6), ("j2", 3), ("j3", 2), ("floor", n), ("j_const", n - 3), ("paper", 6))
    out, at = {}, 0
    for key, size in sizes:
        out[key] = at
        at += size
    out["flags"] = at  # has_paper_gravity, has_q, has_coulomb, coulomb_velocity [rad/s]
    out["size"] = at + 4
    return out


def pack_model(model: NominalModel) -> tuple[np.ndarray, np.ndarray]:
    """The nominal model as (model vector, chain (k, 5)) for the kernel, from its cached lists.

    The floors are already applied to the constant inertias (as :meth:`NominalModel.inertia_list`).
    """
    n = model.n_joints
    at = model_offsets(n)
    vec = np.zeros(at["size"])
    vec[at["sign"] : at["sign"] + n] = model._sign_list
    k1, k2, k3 = model._j_lists
    vec[at["j1"] : at["j1"] + 6] = k1
    vec[at["j2"] : at["j2"] + 3] = k2
    vec[at["j3"] : at["j3"] + 2] = k3
    vec[at["floor"] : at["floor"] + n] = model._floors
    vec[at["j_const"] : at["j_const"] + n - 3] = model._j_const_floored
    paper = model._gp_list
    if paper is not None:
        vec[at["paper"] : at["paper"] + 6] = paper
    f = at["flags"]
    vec[f : f + 4] = (paper is not None, k1[2] != 0.0, model.has_coulomb, model.coulomb_velocity)
    chain = np.zeros((0, 5))
    if model.chain is not None:
        c = model.chain
        chain = np.array([(a, s, *w) for (a, s), w in zip(c._plan, c._w)], dtype=float).reshape(-1, 5)
    return vec, np.ascontiguousarray(chain)


def pack_const(params: ControlParams) -> np.ndarray:
    """Per-joint constants (CONST_ROWS, n), computed exactly as the numpy path computes them."""
    n = params.n_joints
    const = np.zeros((CONST_ROWS, n))
    pole = lowpass_pole(params.cutoff, params.period)
    velocity_pole = lowpass_pole(params.velocity_cutoff, params.period)
    const[POLE] = pole
    const[REST] = 1.0 - pole
    const[VELOCITY_POLE] = velocity_pole
    const[VELOCITY_REST_OVER_PERIOD] = (1.0 - velocity_pole) / params.period
    const[GAIN] = feed_gain(lowpass_pole(params.cutoff, params.period), params.period)
    const[VISCOUS] = params.model.viscous
    const[COULOMB] = params.model.coulomb
    const[KP], const[KD] = params.kp, params.kd
    const[KP_HALF], const[KD_HALF] = 0.5 * params.kp, 0.5 * params.kd
    const[KF] = params.kf
    const[LOWER], const[UPPER] = -params.torque_limit, params.torque_limit
    return const


# ---------------------------------------------------------------------- kernels (compiled)


@_jit
def _inertia_row(q, model, n, out, row):
    """J_n(θ) [kg·m²] of one unit into ``out[row]`` (NominalModel.inertia_list, same arithmetic)."""
    sg, j1, j2, j3 = 0, n, n + 6, n + 9
    floor = n + 11
    j_const = 2 * n + 11
    flags = 3 * n + 14
    t2, t3, t4 = model[sg + 1] * q[1], model[sg + 2] * q[2], model[sg + 3] * q[3]
    s2, c2, s3, c4 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t4)
    s4 = math.sin(t4)
    s2s, s4s, s3s = s2 * s2, s4 * s4, s3 * s3
    if model[flags + 1] != 0.0:
        qq = (
            math.cos(-2 * t2 + t3 + 2 * t4)
            - math.cos(2 * t2 - t3 + 2 * t4)
            + math.cos(2 * t2 + t3 - 2 * t4)
            - math.cos(2 * t2 + t3 + 2 * t4)
        )
    else:
        qq = 0.0
    v1 = (
        model[j1]
        + model[j1 + 1] * s2s
        + model[j1 + 2] * qq
        + model[j1 + 3] * (s2s * s3s * s4s - 2 * s2s * s4s + s4s)
        + model[j1 + 4] * s2s * c4
        + model[j1 + 5] * s2 * c2 * s4 * math.cos(t3)
    )
    v2 = model[j2] + model[j2 + 1] * s3s * s4s + model[j2 + 2] * c4
    v3 = model[j3] + model[j3 + 1] * s4s
    out[row, 0] = max(v1, model[floor])
    out[row, 1] = max(v2, model[floor + 1])
    out[row, 2] = max(v3, model[floor + 2])
    for j in range(3, n):
        out[row, j] = model[j_const + j - 3]


@_jit
def _gravity_row(q, model, chain, scratch, gravity, n, out, row):
    """g(θ) [N·m] of one unit into ``out[row]`` (NominalModel.gravity_list and
    ChainGravity.torques_reference, same arithmetic). scratch (k, 5): cos, sign·sin, e_zᵀR_i."""
    k = chain.shape[0]
    for j in range(n):
        out[row, j] = 0.0
    if k > 0:
        for i in range(k):
            scratch[i, 0] = math.cos(q[i])
            scratch[i, 1] = chain[i, 1] * math.sin(q[i])
        rx, ry, rz = 0.0, 0.0, 1.0
        for i in range(k):
            a = int(chain[i, 0])
            c, sn = scratch[i, 0], scratch[i, 1]
            if a == 0:
                ry, rz = c * ry + sn * rz, -sn * ry + c * rz
            elif a == 1:
                rx, rz = c * rx - sn * rz, sn * rx + c * rz
            else:
                rx, ry = c * rx + sn * ry, -sn * rx + c * ry
            scratch[i, 2], scratch[i, 3], scratch[i, 4] = rx, ry, rz
        wx = wy = wz = 0.0
        for i in range(k - 1, -1, -1):
            if i < k - 1:
                a = int(chain[i + 1, 0])
                c, sn = scratch[i + 1, 0], scratch[i + 1, 1]
                if a == 0:
                    wy, wz = c * wy - sn * wz, sn * wy + c * wz
                elif a == 1:
                    wx, wz = c * wx + sn * wz, -sn * wx + c * wz
                else:
                    wx, wy = c * wx - sn * wy, sn * wx + c * wy
            wx, wy, wz = wx + chain[i, 2], wy + chain[i, 3], wz + chain[i, 4]
            a = int(chain[i, 0])
            rx, ry, rz = scratch[i, 2], scratch[i, 3], scratch[i, 4]
            if a == 0:
                dot = -ry * wz + rz * wy
            elif a == 1:
                dot = rx * wz - rz * wx
            else:
                dot = -rx * wy + ry * wx
            out[row, i] = gravity * chain[i, 1] * dot
    flags = 3 * n + 14
    if model[flags] != 0.0:
        p = 3 * n + 8
        sg1, sg2, sg3 = model[1], model[2], model[3]
        t2, t3, t4 = sg1 * q[1], sg2 * q[2], sg3 * q[3]
        s2, c2, s3, c3 = math.sin(t2), math.cos(t2), math.sin(t3), math.cos(t3)
        s4, c4 = math.sin(t4), math.cos(t4)
        out[row, 1] += sg1 * (model[p] * s2 + model[p + 1] * s4 * c2 * c3 + model[p + 2] * c4 * s2)
        out[row, 2] += sg2 * model[p + 3] * s2 * s3 * s4
        out[row, 3] += sg3 * (model[p + 4] * s2 * c3 * c4 + model[p + 5] * s4 * c2)


@_jit
def _tick(kind, alpha, inputs, state, const, model, chain, gravity, out):
    """One controller tick (see the module docstring for the layouts). Returns OK, BAD_INPUT
    (a non-finite input: nothing was changed) or BAD_TORQUE (a non-finite torque reference: the
    observers were updated, ``out``'s torque rows are not valid). alpha: ReTouch ratio [-];
    gravity [m/s²]: the chain gravity's g."""
    n = inputs.shape[1]
    m = state.shape[0] // STATE_BLOCKS
    # finiteness: a sum is finite only if every term is (overflow of huge inputs counts as bad)
    total = 0.0
    for r in range(inputs.shape[0]):
        for j in range(n):
            total += inputs[r, j]
    if not math.isfinite(total):
        return BAD_INPUT
    flags = 3 * n + 14
    coulomb_velocity = model[flags + 3]
    has_coulomb = model[flags + 2] != 0.0
    scratch = np.empty((chain.shape[0], 5))
    # observers: pseudo-differentiator, J and g, DOB, filtered RFOB (observer_bank.update)
    for i in range(m):
        _inertia_row(inputs[i], model, n, state, INERTIA * m + i)
        _gravity_row(inputs[i], model, chain, scratch, gravity, n, state, GRAVITY * m + i)
        for j in range(n):
            angle = inputs[i, j]
            velocity = const[VELOCITY_POLE, j] * state[VELOCITY * m + i, j] + const[
                VELOCITY_REST_OVER_PERIOD, j
            ] * (angle - state[ANGLE * m + i, j])
            feed = state[INERTIA * m + i, j] * const[GAIN, j] * velocity
            pole, rest = const[POLE, j], const[REST, j]
            dob = pole * state[DOB * m + i, j] + rest * (state[APPLIED * m + i, j] + feed)
            disturbance = dob - feed
            friction = const[VISCOUS, j] * velocity
            if has_coulomb:
                friction += const[COULOMB, j] * math.tanh(velocity / coulomb_velocity)
            modelled = pole * state[MODELLED * m + i, j] + rest * (friction + state[GRAVITY * m + i, j])
            state[ANGLE * m + i, j] = angle
            state[VELOCITY * m + i, j] = velocity
            state[DOB * m + i, j] = dob
            state[DISTURBANCE * m + i, j] = disturbance
            state[MODELLED * m + i, j] = modelled
            state[REACTION * m + i, j] = disturbance - modelled
    # the law (the module of each controller; same grouping of the sums)
    for i in range(m):
        o = m - 1 - i  # the other driven unit (bilateral, ReTouch)
        for j in range(n):
            q = state[ANGLE * m + i, j]
            v = state[VELOCITY * m + i, j]
            inertia = state[INERTIA * m + i, j]
            disturbance = state[DISTURBANCE * m + i, j]
            if kind == BILATERAL:
                position = inertia * (
                    const[KP_HALF, j] * (state[ANGLE * m + o, j] - q)
                    + const[KD_HALF, j] * (state[VELOCITY * m + o, j] - v)
                )
                force = -0.5 * const[KF, j] * (state[REACTION * m, j] + state[REACTION * m + 1, j])
                torque = position + (force + disturbance)
            elif kind == COPY:
                position = inertia * (
                    const[KP_HALF, j] * (inputs[m, j] - q) + const[KD_HALF, j] * (inputs[m + 1, j] - v)
                )
                force = -0.5 * const[KF, j] * (inputs[m + 2, j] + state[REACTION * m, j])
                torque = position + force + disturbance
            elif kind == RETOUCH:
                target = alpha * state[ANGLE * m + o, j] + (1.0 - alpha) * inputs[m, j]
                target_velocity = alpha * state[VELOCITY * m + o, j] + (1.0 - alpha) * inputs[m + 1, j]
                position = inertia * (
                    const[KP_HALF, j] * (target - q) + const[KD_HALF, j] * (target_velocity - v)
                )
                force = (
                    -(1.0 / 3.0)
                    * const[KF, j]
                    * (inputs[m + 2, j] + state[REACTION * m, j] + state[REACTION * m + 1, j])
                )
                torque = position + (force + disturbance)
                if i == 0:
                    out[4 * m, j] = target
                    out[4 * m + 1, j] = target_velocity
                    out[4 * m + 2, j] = inputs[m + 2, j] + state[REACTION * m + 1, j]
            else:  # UNILATERAL: full PD, acceleration feed-forward (J·0 adds nothing)
                position = inertia * (
                    const[KP, j] * (inputs[m, j] - q) + const[KD, j] * (inputs[m + 1, j] - v)
                )
                torque = position + inertia * inputs[m + 2, j] + disturbance
            out[i, j] = torque
    for i in range(m):
        for j in range(n):
            if not math.isfinite(out[i, j]):
                return BAD_TORQUE
    # the clamp, the DOB's next input, and the responses (new rows: results are never overwritten)
    for i in range(m):
        for j in range(n):
            torque = min(max(out[i, j], const[LOWER, j]), const[UPPER, j])
            out[i, j] = torque
            state[APPLIED * m + i, j] = torque
            out[m + i, j] = state[ANGLE * m + i, j]
            out[2 * m + i, j] = state[VELOCITY * m + i, j]
            out[3 * m + i, j] = state[REACTION * m + i, j]
    return OK


# ---------------------------------------------------------------------- the controllers' side


_warm = False


def warm_up() -> float:
    """Compile (or load from the on-disk cache) the kernel once per process, on dummy arrays of
    the real types, so that no tick pays it. Returns the seconds it took (0 when already done)."""
    global _warm
    if _warm:
        return 0.0
    import time

    begin = time.perf_counter()
    n = 8
    model = np.zeros(model_offsets(n)["size"])
    with warnings.catch_warnings():  # a cache that cannot be written is no error: compiled in memory
        warnings.simplefilter("ignore")
        _tick(
            UNILATERAL,
            0.0,
            np.zeros((4, n)),
            np.zeros((STATE_BLOCKS, n)),
            np.zeros((CONST_ROWS, n)),
            model,
            np.zeros((0, 5)),
            0.0,
            np.zeros((4, n)),
        )
    _warm = True
    return time.perf_counter() - begin


class CompiledBank:
    """Observer state of ``count`` driven units for the compiled tick, with the packed constants.

    ``reset`` runs the numpy :class:`ObserverBank`'s (rare; the same initial state on both paths)
    and copies its state in; :attr:`angle`, :attr:`velocity`, :attr:`reaction`, … are views of
    the state blocks (count, n), valid until the next tick.
    """

    def __init__(self, params: ControlParams, count: int, extra_rows: int, kind: int) -> None:
        warm_up()
        self.kind = kind
        n = params.n_joints
        self.count, self.n = count, n
        self._numpy = ObserverBank(params, count)
        self.const = pack_const(params)
        self.model, self.chain = pack_model(params.model)
        chain = params.model.chain
        self.gravity = float(chain.gravity) if chain is not None else 0.0
        self.state = np.zeros((STATE_BLOCKS * count, n))
        self.state[INERTIA * count : (INERTIA + 1) * count] = 1.0
        self.inputs = np.zeros((count + extra_rows, n))
        self.out_rows = 4 * count + (3 if kind == RETOUCH else 0)  # fewer rows: fewer views to make
        self.ready = False

    def block(self, index: int) -> np.ndarray:
        """The (count, n) view of state block ``index`` (ANGLE, VELOCITY, …)."""
        return self.state[index * self.count : (index + 1) * self.count]

    @property
    def angle(self) -> np.ndarray:
        return self.block(ANGLE)

    @property
    def velocity(self) -> np.ndarray:
        return self.block(VELOCITY)

    @property
    def reaction(self) -> np.ndarray:
        return self.block(REACTION)

    @property
    def disturbance(self) -> np.ndarray:
        return self.block(DISTURBANCE)

    @property
    def inertia(self) -> np.ndarray:
        return self.block(INERTIA)

    def reset(self, angle: np.ndarray, velocity: np.ndarray | None = None) -> None:
        """Start at ``angle`` (count, n) [rad] with ``velocity`` [rad/s] (or at rest)."""
        bank = self._numpy
        bank.reset(angle, velocity)
        for index, value in (
            (ANGLE, bank.angle),
            (VELOCITY, bank.velocity),
            (DOB, bank.state),
            (APPLIED, bank.applied),
            (MODELLED, bank.modelled),
            (INERTIA, bank.inertia),
            (GRAVITY, bank.gravity),
            (DISTURBANCE, bank.disturbance),
            (REACTION, bank.reaction),
        ):
            self.block(index)[:] = value
        self.ready = True

    def record_applied(self, torque: np.ndarray) -> None:
        """The torque (count, n) [N·m] applied over the coming period (the DOB's next input)."""
        self.block(APPLIED)[:] = torque

    def step(self, alpha: float) -> tuple[int, np.ndarray]:
        """One compiled tick on :attr:`inputs` (filled by the controller): (status, out)."""
        out = np.empty((self.out_rows, self.n))
        status = _tick(
            self.kind, alpha, self.inputs, self.state, self.const, self.model, self.chain, self.gravity, out
        )
        return status, out
