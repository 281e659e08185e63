"""The compiled controller tick (numba) against the numpy path it replaces.

``test_reference_ticks.py`` pins both paths against the plain reference (1e-12); here: the
kernel's nominal model equals the model's own evaluation bit for bit, the two paths agree tick for
tick (bit for bit without Coulomb friction; with it numpy's vectorised tanh and the C library's
differ by an ulp), the switch, faults, and the fallback when no cache folder is writable.
"""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest
from control_plants import POSE, recording_row

from retouch_console.backend.control import (
    BilateralController,
    ControlParams,
    MotionCopyingController,
    UnilateralController,
    compiled,
)
from retouch_console.backend.control.observer_bank import ObserverBank
from retouch_console.backend.control.types import UnitReading

pytestmark = pytest.mark.skipif(compiled.numba is None, reason="numba is not installed")


@pytest.fixture(params=["paper", None], ids=["paper profile", "configured profile"])
def params(request, config):
    return ControlParams.from_config(config, request.param)


def build(monkeypatch, jit: bool, factory):
    monkeypatch.setenv(compiled.ENV_SWITCH, "0" if jit else "1")
    controller = factory()
    assert controller.compiled == jit
    return controller


def test_kernel_model_terms_equal_the_nominal_model(config, params):
    model = params.model
    vector, chain = compiled.pack_model(model)
    gravity = model.chain.gravity if model.chain is not None else 0.0
    out = np.zeros((2, config.n_joints))
    scratch = np.zeros((len(chain), 5))
    rng = np.random.default_rng(7)
    for _ in range(300):
        q = rng.uniform(config.lower, config.upper)
        compiled._inertia_row(q, vector, config.n_joints, out, 0)
        compiled._gravity_row(q, vector, chain, scratch, gravity, config.n_joints, out, 1)
        np.testing.assert_array_equal(out[0], model.inertia(q))
        np.testing.assert_array_equal(out[1], model.gravity(q))


def test_both_paths_agree_tick_for_tick(config, params, monkeypatch):
    """A bilateral pair moving apart and together, with a NaN tick: same torques and estimates."""
    fast = build(monkeypatch, True, lambda: BilateralController(params))
    plain = build(monkeypatch, False, lambda: BilateralController(params))
    tolerance = 1e-14 if params.model.has_coulomb else 0.0  # tanh: numpy's SIMD vs libm, ≤ 1 ulp
    rng = np.random.default_rng(3)
    start = {"leader": UnitReading(POSE.copy()), "follower": UnitReading(POSE.copy())}
    fast.reset(start)
    plain.reset(start)
    faults = 0
    for tick in range(300):
        offset = 0.3 * np.sin(0.02 * tick + np.arange(config.n_joints))
        readings = {
            "leader": UnitReading(POSE + offset + 1e-3 * rng.standard_normal(config.n_joints)),
            "follower": UnitReading(POSE - offset),
        }
        if tick == 120:
            readings["leader"].angle[5] = np.inf
        a, b = fast.step(readings), plain.step(readings)
        assert a.fault == b.fault
        faults += a.fault is not None
        for unit in fast.units:
            np.testing.assert_allclose(a.torque_ref[unit], b.torque_ref[unit], rtol=0, atol=tolerance)
            for name in ("angle", "velocity", "reaction_torque"):
                np.testing.assert_allclose(
                    getattr(a.responses[unit], name), getattr(b.responses[unit], name), rtol=0, atol=tolerance
                )
        for name in ("angle", "velocity", "torque"):
            np.testing.assert_allclose(
                getattr(a.command, name), getattr(b.command, name), rtol=0, atol=tolerance
            )
    assert faults == 1


def test_the_switch_selects_the_numpy_path(paper_params, monkeypatch):
    monkeypatch.setenv(compiled.ENV_SWITCH, "1")
    assert not compiled.enabled()
    assert type(MotionCopyingController(paper_params).bank) is ObserverBank
    monkeypatch.setenv(compiled.ENV_SWITCH, "0")
    assert compiled.enabled()
    assert type(MotionCopyingController(paper_params).bank) is compiled.CompiledBank
    assert compiled.warm_up() == 0.0  # compiled (or loaded) once per process, by the first controller


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "numpy"])
def test_an_overflowing_torque_is_a_fault_with_zero_torque(paper_params, monkeypatch, jit):
    controller = build(monkeypatch, jit, lambda: MotionCopyingController(paper_params))
    follower = UnitReading(POSE.copy())
    controller.reset({"leader": recording_row(POSE, np.zeros(8), np.zeros(8)), "follower": follower})
    huge = np.full(8, 1e307)  # finite, and so is their sum, but K_p e + K_d ė overflows
    far = recording_row(huge, huge, np.zeros(8))
    with np.errstate(over="ignore", invalid="ignore"):  # the numpy path's overflow warnings
        result = controller.step({"leader": far, "follower": follower})
    assert "non-finite torque reference" in result.fault
    np.testing.assert_array_equal(result.torque_ref["follower"], 0.0)
    good = controller.step({"leader": recording_row(POSE, np.zeros(8), np.zeros(8)), "follower": follower})
    assert good.fault is None and np.all(np.abs(good.torque_ref["follower"]) <= paper_params.torque_limit)


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "numpy"])
def test_unilateral_stepped_before_reset_holds_where_it_is(paper_params, monkeypatch, jit):
    controller = build(monkeypatch, jit, lambda: UnilateralController(paper_params))
    result = controller.step({"follower": UnitReading(POSE.copy())})
    assert result.fault is None
    np.testing.assert_array_equal(result.command.angle, POSE)
    np.testing.assert_array_equal(controller.target_angle, POSE)


@pytest.mark.slow
def test_without_a_writable_cache_folder_the_kernel_compiles_in_memory(tmp_path):
    """A read-only install with no writable home: no cache locator works; the tick still runs."""
    script = """
import numba.core.caching as caching
caching.CacheImpl._locator_classes = []  # no folder anywhere accepts a cache
import numpy as np
from retouch_console.backend.control import ControlParams, RetouchController, compiled
from retouch_console.backend.control.types import UnitReading
from retouch_console.robot import load_robot
assert compiled._tick._cache.__class__.__name__ == "NullCache"
params = ControlParams.from_config(load_robot())
controller = RetouchController(params, 0.5)
units = {"leader": UnitReading(np.full(8, 0.1), np.zeros(8), reaction_torque=np.zeros(8)),
         "follower": UnitReading(np.full(8, 0.1)), "editor": UnitReading(np.full(8, 0.1))}
controller.reset(units)
assert controller.compiled and controller.step(units).fault is None
print("ok")
"""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env[compiled.ENV_SWITCH] = "0"  # this test is about the compiled path whatever the run's switch
    done = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.strip().endswith("ok")


def test_compiled_path_answers_a_malformed_reading_with_a_fault(paper_params, monkeypatch):
    """Rows of the wrong length are copied into the kernel's input array: a fault, not a crash."""
    controller = build(monkeypatch, True, lambda: MotionCopyingController(paper_params))
    follower = UnitReading(POSE.copy())
    row = recording_row(POSE, np.zeros(8), np.zeros(8))
    controller.reset({"leader": row, "follower": follower})
    short = controller.step({"leader": row, "follower": UnitReading(POSE[:7].copy())})
    assert "angle is not 8 numbers" in short.fault
    bad = controller.step({"leader": recording_row(POSE[:5], np.zeros(8), np.zeros(8)), "follower": follower})
    assert "'leader'" in bad.fault
    np.testing.assert_array_equal(bad.torque_ref["follower"], 0.0)
    assert controller.step({"leader": row, "follower": follower}).fault is None
