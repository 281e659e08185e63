"""Disturbance observer (DOB) and reaction force observer (RFOB), one step per joint.

DOB (paper; spec "Building blocks" 2): ``τ̂_dis = g/(s+g)·(τ_ref + J_n g θ̇) − J_n g θ̇``, the
low-pass of ``τ_ref − J_n θ̈`` written without a second derivative. ``τ_ref`` is the torque that
was applied over the last period (the current one is not known yet when the observer runs), and
J_n = J_n(θ) of the current step. Discretization: the low-pass is the exact zero-order-hold one
(:mod:`.filters`), and the ``g`` of the feed term ``J_n g θ̇`` is its discrete equivalent
``g_d = (1 − a)/(a T)`` (→ g as gT → 0), which makes the estimate exactly the discrete low-pass of
``τ_ref − J_n Δθ̇/T``: a step disturbance is then estimated as ``1 − a^k`` after k ticks at any T.
RFOB: ``τ̂_res = τ̂_dis − D θ̇ − g(θ)`` (spec), here with the modelled friction and gravity
passed through the same low-pass first, ``τ̂_res = τ̂_dis − LPF(D θ̇ + g(θ))`` — the reaction
force observer of Murakami et al., which filters everything it subtracts. Both agree at rest;
while the arm moves the unfiltered form reads the DOB's lag on the changing gravity as a force
(0.067 against 0.042 N·m rms on joint 2 of the free simulated arm at 0.2 Hz, docs/control.md).
Sign: τ_res is the torque the robot exerts on what it touches.

Fed with the plant's exact velocity, the estimate of a step disturbance follows it with the time
constant 1/g. Fed with the pseudo-differentiated velocity (cutoff g_v), the estimate of an
*open-loop* step is ``L·L_v`` (L = g/(s+g), L_v = g_v/(s+g_v)), and on a nominal plant each joint
becomes ``θ̈ (1 − βL + βL·L_v) = u`` in closed loop: see ``docs/control.md``.

The steps are the kernels the tick (:mod:`.tick`) runs per joint; from Python they work
element-wise on arrays as well.
"""

from __future__ import annotations

import numpy as np

from retouch_console.backend.control.filters import lowpass_step
from retouch_console.backend.control.jit import kernel


def feed_gain(pole: np.ndarray, period: float) -> np.ndarray:
    """The discrete equivalent g_d = (1 − a)/(a T) [rad/s] of the cutoff, for the DOB's feed term."""
    return (1.0 - pole) / (pole * period)


@kernel(inline=True)
def dob_step(state, torque_applied, inertia, velocity, gain, pole, rest):
    """One DOB step. Returns (new low-pass state [N·m], τ̂_dis [N·m]).

    state: the low-pass state; torque_applied: τ_ref over the last period [N·m]; inertia J_n
    [kg·m²]; velocity θ̇ [rad/s]; gain g_d [rad/s] (:func:`feed_gain`); pole exp(−g T), rest 1 − pole.
    """
    feed = inertia * gain * velocity
    new_state = lowpass_step(state, torque_applied + feed, pole, rest)
    return new_state, new_state - feed


@kernel(inline=True)
def dob_state_for(estimate, inertia, velocity, gain):
    """The DOB state that makes τ̂_dis equal ``estimate`` [N·m] now (observer initialisation)."""
    return estimate + inertia * gain * velocity


@kernel(inline=True)
def rfob_step(modelled, disturbance, friction, gravity, pole, rest):
    """One step of the filtered RFOB. Returns (new low-pass of friction + gravity, τ̂_res) [N·m].

    modelled: the low-pass state of the modelled friction + gravity; pole: exp(−g T), rest 1 − pole.
    """
    new = lowpass_step(modelled, friction + gravity, pole, rest)
    return new, disturbance - new
