"""Four-channel bilateral control on nominal plants, at T = 2 ms and one other T."""

import numpy as np
from control_plants import NominalPlant, run, track

from retouch_console.backend.control import BilateralController, ControlParams

POSE = np.array([0.2, 0.4, 0.3, -1.2, 0.1, -0.4, 0.2, 0.3])


def test_hand_force_against_a_spring_wall_settles_in_both_modes(config, period):
    params = ControlParams.from_config(config, "paper", period=period)
    leader = NominalPlant(params.model, period, POSE)
    follower = NominalPlant(params.model, period, POSE)
    gap, stiffness = 0.05, 20.0
    follower.wall = (np.ones(8, bool), POSE + gap, np.full(8, stiffness), np.full(8, 0.5))
    hand = np.linspace(0.1, 0.4, 8)  # N·m pushing the leader's joints in + direction
    leader.external = -hand  # τ_res = −h (spec "Units, signs, time")
    results = run(BilateralController(params), {"leader": leader, "follower": follower}, int(4.5 / period))
    last = results[-1].responses
    assert np.abs(last["leader"].angle - last["follower"].angle).max() < 1e-3
    assert np.abs(last["leader"].reaction_torque + last["follower"].reaction_torque).max() < 1e-3
    # the follower presses the wall with the hand's force: law of action and reaction
    np.testing.assert_allclose(follower.angle - POSE, gap + hand / stiffness, atol=1e-3)
    np.testing.assert_allclose(last["follower"].reaction_torque, hand, atol=1e-3)
    assert results[-1].fault is None


def test_follower_moves_with_the_leader_in_free_space(config, period):
    params = ControlParams.from_config(config, "paper", period=period)
    leader = NominalPlant(params.model, period, POSE)
    follower = NominalPlant(params.model, period, POSE)

    def push(k):  # a hand pushes for 0.4 s, then stops the leader (a damper: the hand holds still)
        if k * period < 0.4:
            leader.external = -0.2 * np.ones(8)
        elif leader.hand is None:
            leader.external = np.zeros(8)
            leader.hold(leader.angle, 0.0, 0.5)

    results = run(
        BilateralController(params), {"leader": leader, "follower": follower}, int(2 / period), None, push
    )
    assert np.all(np.abs(follower.angle - POSE) > 0.02)  # it moved ...
    gap = np.abs(track(results, "leader") - track(results, "follower"))
    assert gap[-1].max() < 1e-3  # ... and ends where the leader is


def test_command_values_are_the_leaders_responses(config, paper_params):
    leader = NominalPlant(paper_params.model, paper_params.period, POSE)
    follower = NominalPlant(paper_params.model, paper_params.period, POSE + 0.01)
    leader.external = np.full(8, -0.1)
    results = run(BilateralController(paper_params), {"leader": leader, "follower": follower}, 50)
    r = results[-1]
    np.testing.assert_array_equal(r.command.angle, r.responses["leader"].angle)
    np.testing.assert_array_equal(r.command.velocity, r.responses["leader"].velocity)
    np.testing.assert_array_equal(r.command.torque, r.responses["leader"].reaction_torque)
