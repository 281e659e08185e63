"""DOB and RFOB on a nominal plant, at T = 2 ms and one other T.

The step functions are the kernels the controllers' tick runs per joint (:mod:`.tick`); here their
uncompiled twins (the same code) step all joints at once. The last test runs them through a
controller, as the loop does.
"""

import numpy as np
from control_plants import POSE, NominalPlant

from retouch_console.backend.control import ControlParams, UnilateralController, filters, jit, observers
from retouch_console.backend.control.filters import lowpass_pole
from retouch_console.backend.control.observers import feed_gain

pseudo_differentiate = jit.uncompiled(filters.pseudo_differentiate)
dob_state_for = jit.uncompiled(observers.dob_state_for)
dob_step = jit.uncompiled(observers.dob_step)
rfob_step = jit.uncompiled(observers.rfob_step)


def run_dob(params, plant, seconds, external, true_velocity=True):
    """Compensate the plant by the DOB only (acceleration reference 0); record τ̂_dis, τ̂_res.

    The plant: a double integrator per joint, J fixed (the nominal plant J θ̈ = τ − τ_dis).
    """
    period = params.period
    pole = lowpass_pole(params.cutoff, period)
    gain = feed_gain(pole, period)
    start = np.zeros(8)  # the plant is at rest and nothing acts on it yet
    state = dob_state_for(start, plant.inertia(plant.angle), np.zeros(8), gain)
    modelled = np.zeros(8)  # the plant has no friction, no gravity: the RFOB subtracts nothing
    torque, previous, v_pseudo = start.copy(), plant.angle.copy(), np.zeros(8)
    estimates, reactions = [], []
    plant.external = external
    for _ in range(int(round(seconds / period))):
        plant.apply(torque)
        v_pseudo = pseudo_differentiate(v_pseudo, plant.angle, previous, pole, (1 - pole) / period)
        previous = plant.angle.copy()
        v = plant.velocity if true_velocity else v_pseudo
        state, dis = dob_step(state, torque, plant.inertia(plant.angle), v, gain, pole, 1 - pole)
        modelled, reaction = rfob_step(modelled, dis, np.zeros(8), np.zeros(8), pole, 1 - pole)
        estimates.append(dis)
        reactions.append(reaction)
        torque = dis
    return np.array(estimates), np.array(reactions)


def test_step_disturbance_is_rejected_with_time_constant_one_over_g(paper_params, period):
    params = paper_params.with_period(period)
    plant = NominalPlant(params.model, period, POSE, friction=False, gravity=False, fixed_inertia=True)
    step = np.full(8, 0.5)
    _, reaction = run_dob(params, plant, 1.0, step)
    error = np.abs(step - reaction)  # decays as exp(−t/τ)
    t = (np.arange(len(error)) + 1) * period
    g = params.cutoff
    for j in range(8):
        window = (t > 1 / g[j]) & (t < 4 / g[j])
        slope = np.polyfit(t[window], np.log(error[window, j]), 1)[0]
        assert abs(-1 / slope * g[j] - 1) < 0.10, (j, -1 / slope * g[j])
    # rejected: the acceleration has died out, leaving the velocity ∫(τ − d)/J dt = −d/(J g),
    # sampled: −d T / (J (1 − a)) with a = exp(−g T)
    pole = np.exp(-g * period)
    np.testing.assert_allclose(plant.velocity, -step * period / (plant.inertia(POSE) * (1 - pole)), rtol=0.02)


def test_rfob_estimates_a_constant_external_torque_within_1_percent_after_5_over_g(paper_params, period):
    params = paper_params.with_period(period)
    external = np.linspace(-0.8, 0.8, 8)
    plant = NominalPlant(params.model, period, POSE, friction=False, gravity=False, fixed_inertia=True)
    _, reaction = run_dob(params, plant, 0.6, external)
    g = params.cutoff
    for j in range(8):
        k = int(np.ceil(5 / g[j] / period)) - 1
        assert abs(reaction[k, j] - external[j]) <= 0.01 * abs(external[j]), (j, reaction[k, j])


def test_pseudo_differentiated_velocity_gives_the_squared_lowpass_open_loop(paper_params, period):
    """(g/(s+g))² step response 1 − e^(−gt)(1 + gt): the observer and the differentiator in series."""
    params = paper_params.with_period(period)
    plant = NominalPlant(params.model, period, POSE, friction=False, gravity=False, fixed_inertia=True)
    pole = lowpass_pole(params.cutoff, period)
    gain = feed_gain(pole, period)
    external = np.full(8, 0.2)
    plant.external = external
    state, v, previous, out = np.zeros(8), np.zeros(8), plant.angle.copy(), []
    for _ in range(int(round(0.5 / period))):
        plant.apply(np.zeros(8))  # open loop: nothing fed back
        v = pseudo_differentiate(v, plant.angle, previous, pole, (1 - pole) / period)
        previous = plant.angle.copy()
        state, dis = dob_step(state, np.zeros(8), plant.inertia(plant.angle), v, gain, pole, 1 - pole)
        out.append(dis)
    t = (np.arange(len(out)) + 1) * period
    g = params.cutoff
    expected = external * (1 - np.exp(-np.outer(t, g)) * (1 + np.outer(t, g)))
    # tolerance: a sample and a half of delay at the sharpest slope (peak of g² t e^(−gt) = g/e)
    assert np.all(np.abs(np.array(out) - expected) <= external * (g / np.e) * 1.5 * period + 1e-3)


def test_filtered_rfob_reads_no_force_from_a_changing_modelled_torque(paper_params):
    """Gravity that changes as the arm moves: the spec's τ̂_dis − g lags by 1/g and reads a fake
    force; the filtered form (what the controllers use) removes the same low-pass of g."""
    g, period = paper_params.cutoff, paper_params.period
    pole = lowpass_pole(g, period)
    t = np.arange(int(1.0 / period)) * period
    modelled_torque = np.outer(t, np.full(8, 0.75))  # a ramp [N·m], as gravity along a slow move
    state = np.zeros(8)
    disturbance = np.zeros(8)
    plain, filtered = [], []
    for row in modelled_torque:
        disturbance = pole * disturbance + (1 - pole) * row  # an exact DOB sees only the model torque
        state, reaction = rfob_step(state, disturbance, np.zeros(8), row, pole, 1 - pole)
        plain.append(disturbance - row)  # the spec's τ̂_dis − D θ̇ − g(θ), unfiltered
        filtered.append(reaction)
    np.testing.assert_allclose(filtered[-1], 0.0, atol=1e-12)
    assert np.all(np.abs(plain[-1]) > 0.5 * 0.75 / g)  # the lag 0.75/g reads as a force


def test_the_controllers_rfob_filters_what_it_subtracts(config):
    """The RFOB the loop runs (a controller's tick) on a nominal plant with gravity, moved along a
    ramp with nothing touching it: it reads ≈ 0, while the spec's unfiltered form on the same
    tick's estimates, τ̂_dis − D θ̇ − g(θ), reads the DOB's lag on the changing gravity as a force.
    An unfiltered RFOB in the tick makes the two equal and fails here."""
    params = ControlParams.from_config(config, "sim")
    model, period = params.model, params.period
    plant = NominalPlant(model, period, POSE)
    controller = UnilateralController(params, "unit")
    controller.reset({"unit": plant.read()})
    rate = np.full(8, 0.3)  # rad/s on every joint
    read, unfiltered, gravity = [], [], []
    for k in range(int(round(1.5 / period))):
        controller.set_target(POSE + rate * k * period, rate)
        result = controller.step({"unit": plant.read()})
        plant.apply(result.torque_ref["unit"])
        bank = controller.bank
        read.append(result.responses["unit"].reaction_torque.copy())
        unfiltered.append(bank.disturbance[0] - model.friction(bank.velocity[0]) - bank.gravity[0])
        gravity.append(bank.gravity[0].copy())
    settled = slice(int(round(0.75 / period)), None)  # ≥ 5/g of the slowest observer (10 rad/s)
    read_rms = np.sqrt((np.array(read)[settled] ** 2).mean(axis=0))
    lag_rms = np.sqrt((np.array(unfiltered)[settled] ** 2).mean(axis=0))
    moving_gravity = np.ptp(np.array(gravity)[settled], axis=0) > 0.1  # N·m along the ramp
    assert moving_gravity[1] and np.all(lag_rms[moving_gravity] > 0.01), lag_rms
    assert np.all(read_rms[moving_gravity] < 0.25 * lag_rms[moving_gravity]), (read_rms, lag_rms)
