"""The controllers' ticks pinned against a straightforward reference implementation.

The reference below writes the observers and the paper's laws plainly, one numpy expression per
equation, from the public nominal model (``inertia``, ``gravity``, ``friction``). Every controller
runs a few hundred ticks on the same deterministic inputs (moving, quantized angles; a recorded
leader; torques that hit the clamp; a NaN tick; α changed live) and every output of every tick
must agree within 1e-12: the tuned hot path may regroup the arithmetic, never change it. Every
test runs on both paths of the controllers: the compiled tick (:mod:`.tick`, numba) and its
uncompiled twin (``RETOUCH_NO_JIT=1``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from retouch_console.backend.control import (
    BilateralController,
    ControlParams,
    MotionCopyingController,
    RetouchController,
    UnilateralController,
    jit,
)
from retouch_console.backend.control.types import UnitReading

TICKS = 400
TOL = 1e-12


class ReferenceBank:
    """Pseudo-differentiator, DOB and filtered RFOB of ``count`` units, written plainly."""

    def __init__(self, params: ControlParams, count: int) -> None:
        self.p, self.m = params, params.model
        self.a = np.exp(-params.cutoff * params.period)
        self.av = np.exp(-params.velocity_cutoff * params.period)
        self.gd = (1.0 - self.a) / (self.a * params.period)
        self.count = count
        self.ready = False

    def reset(self, angle, velocity=None) -> None:
        angle = np.array(angle, dtype=float)
        velocity = np.zeros_like(angle) if velocity is None else np.array(velocity, dtype=float)
        self.angle, self.velocity = angle, velocity
        self.inertia = np.array([self.m.inertia(q) for q in angle])
        gravity = np.array([self.m.gravity(q) for q in angle])
        self.disturbance = self.m.friction(velocity) + gravity
        self.state = self.disturbance + self.inertia * self.gd * velocity
        self.applied = self.disturbance.copy()
        self.modelled = self.disturbance.copy()
        self.reaction = np.zeros_like(angle)
        self.ready = True

    def update(self, angle) -> None:
        T = self.p.period
        velocity = self.av * self.velocity + (1.0 - self.av) * (angle - self.angle) / T
        inertia = np.array([self.m.inertia(q) for q in angle])
        gravity = np.array([self.m.gravity(q) for q in angle])
        feed = inertia * self.gd * velocity
        self.state = self.a * self.state + (1.0 - self.a) * (self.applied + feed)
        self.disturbance = self.state - feed
        self.modelled = self.a * self.modelled + (1.0 - self.a) * (self.m.friction(velocity) + gravity)
        self.reaction = self.disturbance - self.modelled
        self.angle, self.velocity, self.inertia = angle, velocity, inertia


class Reference:
    """One controller, plainly: returns (torques (m, n), responses {unit: 3 arrays}, command, fault)."""

    def __init__(self, kind: str, params: ControlParams, alpha: float = 0.5, unit: str = "follower"):
        self.kind, self.p, self.alpha = kind, params, alpha
        self.units, self.driven = {
            "bilateral": (("leader", "follower"), ("leader", "follower")),
            "copy": (("leader", "follower"), ("follower",)),
            "retouch": (("leader", "follower", "editor"), ("follower", "editor")),
            "unilateral": ((unit,), (unit,)),
        }[kind]
        self.bank = ReferenceBank(params, len(self.driven))
        self.target = (None, np.zeros(params.n_joints))

    def reset(self, readings) -> None:
        self.bank.reset([readings[u].angle for u in self.driven])
        self.target = (self.bank.angle[0].copy(), np.zeros(self.p.n_joints))

    def step(self, readings):
        p, b, n = self.p, self.bank, self.p.n_joints
        angle = np.array([readings[u].angle for u in self.driven], dtype=float)
        recorded = [readings[u] for u in self.units if u not in self.driven]
        inputs = [angle] + [x for r in recorded for x in (r.angle, r.velocity, r.reaction_torque)]
        if self.kind == "unilateral":
            inputs += list(self.target)
        if not all(np.all(np.isfinite(x)) for x in inputs):
            b.applied = np.zeros((len(self.driven), n))
            return b.applied.copy(), None, None, "fault"
        b.update(angle)
        q, v, r, J, d = b.angle, b.velocity, b.reaction, b.inertia, b.disturbance
        if self.kind == "bilateral":
            torque = 0.5 * J * (p.kp * (q[::-1] - q) + p.kd * (v[::-1] - v)) - 0.5 * p.kf * (r[0] + r[1]) + d
            command = (q[0], v[0], r[0])
        elif self.kind == "copy":
            lead = recorded[0]
            torque = (
                0.5 * J * (p.kp * (lead.angle - q) + p.kd * (lead.velocity - v))
                - 0.5 * p.kf * (lead.reaction_torque + r)
                + d
            )
            command = (lead.angle, lead.velocity, lead.reaction_torque)
        elif self.kind == "retouch":
            lead, a = recorded[0], self.alpha
            goal = a * q[::-1] + (1 - a) * lead.angle
            goal_v = a * v[::-1] + (1 - a) * lead.velocity
            torque = (
                0.5 * J * (p.kp * (goal - q) + p.kd * (goal_v - v))
                - p.kf * (lead.reaction_torque + r[0] + r[1]) / 3.0
                + d
            )
            command = (goal[0], goal_v[0], lead.reaction_torque + r[1])
        else:
            goal, goal_v = self.target
            torque = J * (p.kp * (goal - q) + p.kd * (goal_v - v)) + d
            command = (goal, goal_v, np.zeros(n))
        torque = np.clip(torque, -p.torque_limit, p.torque_limit)
        b.applied = torque
        responses = {u: (q[i], v[i], r[i]) for i, u in enumerate(self.driven)}
        for u, rec in zip([u for u in self.units if u not in self.driven], recorded):
            responses[u] = (rec.angle, rec.velocity, rec.reaction_torque)
        return torque, responses, command, None


def inputs(config, tick: int, seed: int):
    """Deterministic readings of tick ``tick``: slow motions, quantized, with fast parts that
    saturate the torque now and then, and a NaN at tick 150 on the follower."""
    rng = np.random.default_rng(seed * 100003 + tick)
    n = config.n_joints
    step = 2 * math.pi / config.simulation.encoder_ticks
    mid = 0.5 * (config.lower + config.upper)
    span = 0.15 * (config.upper - config.lower)
    t = tick * 0.002
    phase = np.arange(n)
    jump = 2.0 * (1.0 if (tick // 60) % 2 else -1.0)  # square wave: large errors, clamped torques

    def sensor(offset):
        return (
            np.round((mid + span * np.sin(0.7 * t + phase + offset) + 0.002 * rng.standard_normal(n)) / step)
            * step
        )

    leader = UnitReading(
        angle=mid + span * np.sin(0.7 * t + phase) + jump * (tick % 120 < 10),
        velocity=0.7 * span * np.cos(0.7 * t + phase) + 10 * jump * (tick % 120 < 10),
        reaction_torque=0.2 * np.sin(1.3 * t + phase) + 0.01 * rng.standard_normal(n),
    )
    follower = sensor(0.01)
    if tick == 150:
        follower = follower.copy()
        follower[2] = np.nan
    return {
        "recorded": leader,
        "leader": UnitReading(sensor(-0.02)),
        "follower": UnitReading(follower),
        "editor": UnitReading(sensor(0.03) + 0.05 * (tick > 200)),
    }


def close(a, b) -> bool:
    return bool(np.all(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float)) <= TOL))


def check(result, expected, driven, tick) -> None:
    torque, responses, command, fault = expected
    assert (result.fault is None) == (fault is None), f"tick {tick}: fault {result.fault!r}"
    for i, unit in enumerate(driven):
        assert close(result.torque_ref[unit], torque[i]), f"tick {tick}: torque of {unit}"
    if fault is not None:
        return
    for unit, values in responses.items():
        got = result.responses[unit]
        for name, a, b in zip(
            ("angle", "velocity", "reaction"), (got.angle, got.velocity, got.reaction_torque), values
        ):
            assert close(a, b), f"tick {tick}: {unit} {name}"
    for name, a, b in zip(
        ("angle", "velocity", "torque"),
        (result.command.angle, result.command.velocity, result.command.torque),
        command,
    ):
        assert close(a, b), f"tick {tick}: command {name}"


@pytest.fixture(autouse=True, params=["compiled", "uncompiled"])
def path(request, monkeypatch):
    """The controllers' path for the whole test (decided when a controller is built)."""
    if request.param == "compiled" and jit.numba is None:
        pytest.skip("numba is not installed")
    monkeypatch.setenv(jit.ENV_SWITCH, "1" if request.param == "uncompiled" else "0")
    return request.param


@pytest.fixture(params=["paper", None], ids=["paper profile", "configured profile"])
def params(request, config):
    return ControlParams.from_config(config, request.param)


def run(config, path, controller, reference, seed, units_of, between=None):
    assert controller.compiled == (path == "compiled")
    first = units_of(inputs(config, 0, seed))
    controller.reset(first)
    reference.reset(first)
    kept = []
    for tick in range(1, TICKS):
        if between is not None:
            between(tick)
        readings = units_of(inputs(config, tick, seed))
        result = controller.step(readings)
        check(result, reference.step(readings), controller.driven, tick)
        kept.append(result)
    return kept


def test_bilateral_matches_the_reference(config, params, path):
    def units(r):
        return {"leader": r["leader"], "follower": r["follower"]}

    kept = run(config, path, BilateralController(params), Reference("bilateral", params), 1, units)
    assert sum(r.fault is not None for r in kept) == 1


def test_motion_copying_matches_the_reference(config, params, path):
    def units(r):
        return {"leader": r["recorded"], "follower": r["follower"]}

    kept = run(config, path, MotionCopyingController(params), Reference("copy", params), 2, units)
    saturated = [
        r for r in kept if r.fault is None and np.any(np.abs(r.torque_ref["follower"]) >= params.torque_limit)
    ]
    assert saturated, "the inputs must exercise the clamp"


def test_retouch_matches_the_reference_with_alpha_changed_live(config, params, path):
    def units(r):
        return {"leader": r["recorded"], "follower": r["follower"], "editor": r["editor"]}

    controller = RetouchController(params, 0.5)
    reference = Reference("retouch", params, 0.5)

    def between(tick):
        if tick in (100, 250):
            alpha = {100: 0.8, 250: 0.2}[tick]
            controller.set_alpha(alpha)
            reference.alpha = alpha

    run(config, path, controller, reference, 3, units, between)


def test_unilateral_matches_the_reference_with_moving_targets(config, params, path):
    def units(r):
        return {"editor": r["editor"]}

    controller = UnilateralController(params, "editor")
    reference = Reference("unilateral", params, unit="editor")
    home = 0.5 * (config.lower + config.upper)

    def between(tick):
        if tick >= 50:
            goal = home + 0.1 * math.sin(0.01 * tick)
            rate = np.full(config.n_joints, 0.5 * math.cos(0.01 * tick))
            controller.set_target(home + goal - home.mean(), rate)
            reference.target = (home + goal - home.mean(), rate)

    run(config, path, controller, reference, 4, units, between)


def test_results_are_not_overwritten_by_later_ticks(config, params):
    controller = RetouchController(params, 0.5)
    first = inputs(config, 0, 5)
    units = {u: first[k] for u, k in (("leader", "recorded"), ("follower", "follower"), ("editor", "editor"))}
    controller.reset(units)
    results, copies = [], []
    for tick in range(1, 30):
        r = inputs(config, tick, 5)
        result = controller.step({"leader": r["recorded"], "follower": r["follower"], "editor": r["editor"]})
        results.append(result)
        copies.append(
            [result.torque_ref[u].copy() for u in controller.driven]
            + [
                x.copy()
                for u in controller.units
                for x in (
                    result.responses[u].angle,
                    result.responses[u].velocity,
                    result.responses[u].reaction_torque,
                )
            ]
            + [result.command.angle.copy(), result.command.velocity.copy(), result.command.torque.copy()]
        )
    for result, saved in zip(results, copies):
        now = (
            [result.torque_ref[u] for u in controller.driven]
            + [
                x
                for u in controller.units
                for x in (
                    result.responses[u].angle,
                    result.responses[u].velocity,
                    result.responses[u].reaction_torque,
                )
            ]
            + [result.command.angle, result.command.velocity, result.command.torque]
        )
        for a, b in zip(now, saved):
            np.testing.assert_array_equal(a, b)
