"""One controller tick, written once: observers, nominal model, law and clamp of every driven unit.

:func:`tick` runs, per driven unit, the pseudo-differentiator (:mod:`.filters`), J_n(θ) and g(θ)
of the nominal model (:mod:`.nominal`), the DOB and the filtered RFOB (:mod:`.observers`), then
the controller's law (:mod:`.laws`: bilateral, motion copying, ReTouch or unilateral) and the
clamp, on explicit preallocated arrays. It is a :func:`~.jit.kernel`: compiled by numba it costs
a few microseconds (a numpy version of the same arithmetic costs dozens of 0.3–0.5 µs calls on
8-element arrays); its uncompiled twin is the reference path (``RETOUCH_NO_JIT=1``).

Array layouts (n joints, m driven units):

- ``state`` (STATE_BLOCKS, m, n), persistent: blocks ANGLE [rad], VELOCITY [rad/s], DOB (low-pass
  state [N·m]), APPLIED (τ_ref of the last period [N·m]), MODELLED (low-passed friction + gravity
  [N·m]), INERTIA [kg·m²], GRAVITY [N·m], DISTURBANCE [N·m], REACTION [N·m].
- ``inputs`` (m + e, n): the driven units' angles [rad], then e extra rows from row m: a
  recording's angle, velocity, reaction torque (copy, ReTouch: RECORDED_*) or the target's angle,
  velocity, acceleration (unilateral: TARGET_*).
- ``const`` (CONST_ROWS, n): per-joint constants (poles, gains, clamp bounds): :func:`pack_const`.
- ``model``: the nominal model's vector (:class:`~.nominal.ModelLayout`); ``chain`` (k, 5): its
  chain table.
- ``out`` (:func:`output_rows`, n), new every tick: blocks of m rows OUT_TORQUE [N·m], OUT_ANGLE,
  OUT_VELOCITY, OUT_REACTION, then the three command rows θ_cmd, θ̇_cmd, τ_cmd (ReTouch fills them).
"""

from __future__ import annotations

import math
import time
import warnings
from typing import NamedTuple

import numpy as np

from retouch_console.backend.control.filters import lowpass_pole, pseudo_differentiate
from retouch_console.backend.control.jit import enabled, kernel, uncompiled
from retouch_console.backend.control.laws import clamp, paper_law, unilateral_law
from retouch_console.backend.control.nominal import (
    friction_of,
    gravity_into,
    inertia_into,
    model_layout,
)
from retouch_console.backend.control.observers import dob_state_for, dob_step, feed_gain, rfob_step

# Controller laws (the kernel's ``kind``).
BILATERAL, COPY, RETOUCH, UNILATERAL = 0, 1, 2, 3

# Blocks of ``state``.
ANGLE, VELOCITY, DOB, APPLIED, MODELLED, INERTIA, GRAVITY, DISTURBANCE, REACTION = range(9)
STATE_BLOCKS = 9

# Rows of ``const``.
POLE, REST, VELOCITY_POLE, VELOCITY_REST_OVER_PERIOD, GAIN, KP, KD, KP_HALF, KD_HALF, KF, LOWER, UPPER = (
    range(12)
)
CONST_ROWS = 12

# Extra input rows, counted from row m: a recording's, or a unilateral target's.
RECORDED_ANGLE, RECORDED_VELOCITY, RECORDED_TORQUE = range(3)
TARGET_ANGLE, TARGET_VELOCITY, TARGET_ACCELERATION = range(3)

# Blocks of ``out`` (m rows each), then the command rows.
OUT_TORQUE, OUT_ANGLE, OUT_VELOCITY, OUT_REACTION, OUT_COMMAND = range(5)
COMMAND_ANGLE, COMMAND_VELOCITY, COMMAND_TORQUE = range(3)

# Kernel status.
OK, BAD_INPUT, BAD_TORQUE = 0, 1, 2


@kernel(inline=True)
def out_row(block, m, i):
    """Row of ``out`` of unit ``i`` in ``block`` (OUT_TORQUE..OUT_REACTION), or of command value
    ``i`` (COMMAND_*) for block OUT_COMMAND; m driven units."""
    return block * m + i


class OutputRows(NamedTuple):
    """The rows of ``out`` by name for m driven units: per unit (m,) and the command (3,)."""

    torque: tuple[int, ...]
    angle: tuple[int, ...]
    velocity: tuple[int, ...]
    reaction: tuple[int, ...]
    command: tuple[int, int, int]
    count: int


def output_rows(m: int) -> OutputRows:
    """:class:`OutputRows` of m driven units (the kernel's :func:`out_row`)."""
    row = uncompiled(out_row)
    units = [tuple(row(block, m, i) for i in range(m)) for block in range(OUT_COMMAND)]
    command = tuple(row(OUT_COMMAND, m, c) for c in range(3))
    return OutputRows(*units, command, row(OUT_COMMAND, m, 3))


def pack_const(params) -> np.ndarray:
    """Per-joint constants (CONST_ROWS, n) of :class:`~.params.ControlParams`: the observers' poles
    and gains, the laws' gains (½K_p and ½K_d scaled once: exact), the clamp's bounds."""
    const = np.zeros((CONST_ROWS, params.n_joints))
    pole = lowpass_pole(params.cutoff, params.period)
    velocity_pole = lowpass_pole(params.velocity_cutoff, params.period)
    const[POLE] = pole
    const[REST] = 1.0 - pole
    const[VELOCITY_POLE] = velocity_pole
    const[VELOCITY_REST_OVER_PERIOD] = (1.0 - velocity_pole) / params.period
    const[GAIN] = feed_gain(pole, params.period)
    const[KP], const[KD] = params.kp, params.kd
    const[KP_HALF], const[KD_HALF] = 0.5 * params.kp, 0.5 * params.kd
    const[KF] = params.kf
    const[LOWER], const[UPPER] = -params.torque_limit, params.torque_limit
    return const


@kernel
def all_finite(values):
    """True when every value of a 2-D array is finite (one sum: finite only if every term is;
    an overflow of huge inputs counts as not finite)."""
    total = 0.0
    for r in range(values.shape[0]):
        for j in range(values.shape[1]):
            total += values[r, j]
    return math.isfinite(total)


@kernel
def reset_state(angle, velocity, state, const, model, chain):
    """Start every unit at ``angle`` [rad] moving at ``velocity`` [rad/s] (m, n), the RFOB at zero:
    the disturbance estimate, the DOB's "last applied torque" and the RFOB's low-pass all start at
    the modelled friction + gravity, so that the first tick holds the arm against gravity."""
    m, n = angle.shape[0], angle.shape[1]
    at = model_layout(n)
    frames = np.empty((chain.shape[0], 5))
    for i in range(m):
        inertia_into(angle[i], model, state[INERTIA, i])
        gravity_into(angle[i], model, chain, frames, state[GRAVITY, i])
        for j in range(n):
            v = velocity[i, j]
            estimate = friction_of(v, model, at, j) + state[GRAVITY, i, j]
            state[ANGLE, i, j] = angle[i, j]
            state[VELOCITY, i, j] = v
            state[DISTURBANCE, i, j] = estimate
            state[DOB, i, j] = dob_state_for(estimate, state[INERTIA, i, j], v, const[GAIN, j])
            state[APPLIED, i, j] = estimate
            state[MODELLED, i, j] = estimate
            state[REACTION, i, j] = 0.0


@kernel(inline=True)
def observe(angle, state, i, const, model, at, chain, frames):
    """The observers of unit ``i`` at the new sensor ``angle`` [rad] (n,): velocity, J, g, τ̂_dis
    and the filtered τ̂_res, into ``state``."""
    inertia_into(angle, model, state[INERTIA, i])
    gravity_into(angle, model, chain, frames, state[GRAVITY, i])
    for j in range(angle.shape[0]):
        velocity = pseudo_differentiate(
            state[VELOCITY, i, j], angle[j], state[ANGLE, i, j], const[VELOCITY_POLE, j],
            const[VELOCITY_REST_OVER_PERIOD, j],
        )  # fmt: skip
        pole, rest = const[POLE, j], const[REST, j]
        dob, disturbance = dob_step(
            state[DOB, i, j], state[APPLIED, i, j], state[INERTIA, i, j], velocity, const[GAIN, j], pole, rest
        )
        friction = friction_of(velocity, model, at, j)
        modelled, reaction = rfob_step(
            state[MODELLED, i, j], disturbance, friction, state[GRAVITY, i, j], pole, rest
        )
        state[ANGLE, i, j] = angle[j]
        state[VELOCITY, i, j] = velocity
        state[DOB, i, j] = dob
        state[DISTURBANCE, i, j] = disturbance
        state[MODELLED, i, j] = modelled
        state[REACTION, i, j] = reaction


@kernel
def tick(kind, alpha, inputs, state, const, model, chain, out):
    """One controller tick (see the module docstring for the layouts). Returns OK, BAD_INPUT
    (a non-finite input: nothing was changed) or BAD_TORQUE (a non-finite torque reference: the
    observers were updated, ``out``'s torque rows are not valid). alpha: ReTouch ratio [-]."""
    m, n = state.shape[1], state.shape[2]
    if not all_finite(inputs):
        return BAD_INPUT
    at = model_layout(n)
    frames = np.empty((chain.shape[0], 5))
    for i in range(m):
        observe(inputs[i], state, i, const, model, at, chain, frames)
    extra = m  # the first extra input row
    for i in range(m):
        other = m - 1 - i  # the other driven unit (bilateral, ReTouch)
        row = out_row(OUT_TORQUE, m, i)
        for j in range(n):
            q, v = state[ANGLE, i, j], state[VELOCITY, i, j]
            inertia, disturbance = state[INERTIA, i, j], state[DISTURBANCE, i, j]
            kp_half, kd_half, kf = const[KP_HALF, j], const[KD_HALF, j], const[KF, j]
            if kind == BILATERAL:
                torque = paper_law(
                    inertia, kp_half, kd_half, kf, 0.5, state[ANGLE, other, j] - q,
                    state[VELOCITY, other, j] - v, state[REACTION, 0, j] + state[REACTION, 1, j], disturbance,
                )  # fmt: skip
            elif kind == COPY:
                torque = paper_law(
                    inertia, kp_half, kd_half, kf, 0.5, inputs[extra + RECORDED_ANGLE, j] - q,
                    inputs[extra + RECORDED_VELOCITY, j] - v,
                    inputs[extra + RECORDED_TORQUE, j] + state[REACTION, 0, j], disturbance,
                )  # fmt: skip
            elif kind == RETOUCH:
                recorded = inputs[extra + RECORDED_TORQUE, j]
                target = alpha * state[ANGLE, other, j] + (1.0 - alpha) * inputs[extra + RECORDED_ANGLE, j]
                target_velocity = (
                    alpha * state[VELOCITY, other, j] + (1.0 - alpha) * inputs[extra + RECORDED_VELOCITY, j]
                )
                torque = paper_law(
                    inertia, kp_half, kd_half, kf, 1.0 / 3.0, target - q, target_velocity - v,
                    recorded + state[REACTION, 0, j] + state[REACTION, 1, j], disturbance,
                )  # fmt: skip
                if i == 0:  # the follower's command values (what the session records)
                    out[out_row(OUT_COMMAND, m, COMMAND_ANGLE), j] = target
                    out[out_row(OUT_COMMAND, m, COMMAND_VELOCITY), j] = target_velocity
                    out[out_row(OUT_COMMAND, m, COMMAND_TORQUE), j] = recorded + state[REACTION, 1, j]
            else:  # UNILATERAL: full PD, acceleration feed-forward
                torque = unilateral_law(
                    inertia, const[KP, j], const[KD, j], inputs[extra + TARGET_ANGLE, j] - q,
                    inputs[extra + TARGET_VELOCITY, j] - v, inputs[extra + TARGET_ACCELERATION, j],
                    disturbance,
                )  # fmt: skip
            out[row, j] = torque
    for i in range(m):
        row = out_row(OUT_TORQUE, m, i)
        for j in range(n):
            if not math.isfinite(out[row, j]):
                return BAD_TORQUE
    # the clamp, the DOB's next input, and the responses (new rows: results are never overwritten)
    for i in range(m):
        torque_row, angle_row = out_row(OUT_TORQUE, m, i), out_row(OUT_ANGLE, m, i)
        velocity_row, reaction_row = out_row(OUT_VELOCITY, m, i), out_row(OUT_REACTION, m, i)
        for j in range(n):
            torque = clamp(out[torque_row, j], const[LOWER, j], const[UPPER, j])
            out[torque_row, j] = torque
            state[APPLIED, i, j] = torque
            out[angle_row, j] = state[ANGLE, i, j]
            out[velocity_row, j] = state[VELOCITY, i, j]
            out[reaction_row, j] = state[REACTION, i, j]
    return OK


_warm = False


def warm_up() -> float:
    """Compile (or load from the on-disk cache) the kernels once per process, on dummy arrays of
    the real types, so that no tick pays it. Returns the seconds it took (0 when already done or
    when the kernels do not run compiled).

    A plant profile's model vector and chain table are read-only arrays, another type to numba
    than writable ones: both are warmed (a type missed here was a 10–17 ms first tick)."""
    global _warm
    if _warm or not enabled():
        return 0.0
    begin = time.perf_counter()
    n, m = 8, 1
    with warnings.catch_warnings():  # a cache that cannot be written is no error: compiled in memory
        warnings.simplefilter("ignore")
        for writeable in (False, True):
            model, chain = np.zeros(model_layout(n).size), np.zeros((0, 5))
            model.flags.writeable = chain.flags.writeable = writeable
            state, const = np.zeros((STATE_BLOCKS, m, n)), np.zeros((CONST_ROWS, n))
            reset_state(np.zeros((m, n)), np.zeros((m, n)), state, const, model, chain)
            tick(
                UNILATERAL,
                0.0,
                np.zeros((m + 3, n)),
                state,
                const,
                model,
                chain,
                np.zeros((output_rows(m).count, n)),
            )
    _warm = True
    return time.perf_counter() - begin
