"""The compiled controller tick (numba) against its uncompiled twin (the same source, interpreted).

``test_reference_ticks.py`` pins both paths against the plain reference (1e-12); here: the
compiled nominal model equals its twin bit for bit, the two paths agree tick for tick (bit for
bit without Coulomb friction; with it the compiled and the interpreter's tanh may differ by an
ulp), the switch, faults, and the fallback when no cache folder is writable.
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
    jit,
    nominal,
    tick,
)
from retouch_console.backend.control.types import UnitReading

pytestmark = pytest.mark.skipif(jit.numba is None, reason="numba is not installed")
ENV_SWITCH = jit.ENV_SWITCH


@pytest.fixture(params=["paper", None], ids=["paper profile", "configured profile"])
def params(request, config):
    return ControlParams.from_config(config, request.param)


def build(monkeypatch, jit: bool, factory):
    monkeypatch.setenv(ENV_SWITCH, "0" if jit else "1")
    controller = factory()
    assert controller.compiled == jit
    return controller


def test_compiled_model_terms_equal_the_uncompiled_twin(config, params):
    model = params.model
    vector, chain = model.vector, model.chain_table
    frames = np.zeros((len(chain), 5))
    rng = np.random.default_rng(7)
    for _ in range(300):
        q = rng.uniform(config.lower, config.upper)
        for kernel, args in (
            (nominal.inertia_into, (q, vector)),
            (nominal.gravity_into, (q, vector, chain, frames)),
        ):
            fast, plain = np.zeros(config.n_joints), np.zeros(config.n_joints)
            kernel(*args, fast)
            jit.uncompiled(kernel)(*args, plain)
            np.testing.assert_array_equal(fast, plain)


def test_the_model_layout_is_computed_and_fills_the_vector(config, params):
    """Every offset of the model vector is named and computed (no field overlaps another)."""
    n = config.n_joints
    at = nominal.model_layout(n)
    assert at == jit.uncompiled(nominal.model_layout)(n)
    assert len(params.model.vector) == at.size
    sizes = {"sign": n, "j1": 6, "j2": 3, "j3": 2, "floor": n, "j_const": n - 3, "paper": 6, "viscous": n}
    sizes |= {"coulomb": n, "has_paper": 1, "has_q": 1, "has_coulomb": 1, "coulomb_velocity": 1}
    sizes |= {"chain_gravity": 1}
    covered = sorted((getattr(at, k), getattr(at, k) + size) for k, size in sizes.items())
    assert covered[0][0] == 0 and covered[-1][1] == at.size
    assert all(a[1] == b[0] for a, b in zip(covered, covered[1:]))


def test_both_paths_agree_tick_for_tick(config, params, monkeypatch):
    """A bilateral pair moving apart and together, with a NaN tick: same torques and estimates."""
    fast = build(monkeypatch, True, lambda: BilateralController(params))
    plain = build(monkeypatch, False, lambda: BilateralController(params))
    tolerance = 1e-14 if params.model.has_coulomb else 0.0  # tanh: compiled vs libm, ≤ 1 ulp
    rng = np.random.default_rng(3)
    start = {"leader": UnitReading(POSE.copy()), "follower": UnitReading(POSE.copy())}
    fast.reset(start)
    plain.reset(start)
    faults = 0
    for k in range(300):
        offset = 0.3 * np.sin(0.02 * k + np.arange(config.n_joints))
        readings = {
            "leader": UnitReading(POSE + offset + 1e-3 * rng.standard_normal(config.n_joints)),
            "follower": UnitReading(POSE - offset),
        }
        if k == 120:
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


def test_the_switch_selects_the_uncompiled_twin(paper_params, monkeypatch):
    monkeypatch.setenv(ENV_SWITCH, "1")
    assert not jit.enabled()
    bank = MotionCopyingController(paper_params).bank
    assert bank._tick is jit.uncompiled(tick.tick) and not hasattr(bank._tick, "py_func")
    monkeypatch.setenv(ENV_SWITCH, "0")
    assert jit.enabled()
    assert MotionCopyingController(paper_params).bank._tick is tick.tick
    assert tick.warm_up() == 0.0  # compiled (or loaded) once per process, by the first controller


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "uncompiled"])
def test_an_overflowing_torque_is_a_fault_with_zero_torque(paper_params, monkeypatch, jit):
    controller = build(monkeypatch, jit, lambda: MotionCopyingController(paper_params))
    follower = UnitReading(POSE.copy())
    controller.reset({"leader": recording_row(POSE, np.zeros(8), np.zeros(8)), "follower": follower})
    huge = np.full(8, 1e307)  # finite, and so is their sum, but K_p e + K_d ė overflows
    far = recording_row(huge, huge, np.zeros(8))
    with np.errstate(over="ignore", invalid="ignore"):  # numpy scalars' overflow warnings
        result = controller.step({"leader": far, "follower": follower})
    assert "non-finite torque reference" in result.fault
    np.testing.assert_array_equal(result.torque_ref["follower"], 0.0)
    good = controller.step({"leader": recording_row(POSE, np.zeros(8), np.zeros(8)), "follower": follower})
    assert good.fault is None and np.all(np.abs(good.torque_ref["follower"]) <= paper_params.torque_limit)


@pytest.mark.parametrize("jit", [True, False], ids=["compiled", "uncompiled"])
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
from retouch_console.backend.control import ControlParams, RetouchController, tick
from retouch_console.backend.control.types import UnitReading
from retouch_console.robot import load_robot
assert tick.tick._cache.__class__.__name__ == "NullCache"
params = ControlParams.from_config(load_robot())
controller = RetouchController(params, 0.5)
units = {"leader": UnitReading(np.full(8, 0.1), np.zeros(8), reaction_torque=np.zeros(8)),
         "follower": UnitReading(np.full(8, 0.1)), "editor": UnitReading(np.full(8, 0.1))}
controller.reset(units)
assert controller.compiled and controller.step(units).fault is None
print("ok")
"""
    env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
    env[ENV_SWITCH] = "0"  # this test is about the compiled path whatever the run's switch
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


FIRST_TICKS = """
import sys
import numpy as np
from retouch_console.backend.control import jit
from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.headless import make_engine
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.tasks.scenes import scene_named
from retouch_console.robot import load_robot

config = load_robot("crane_x7")
engine = make_engine(config, RecordingStore(sys.argv[1]), ("leader", "follower", "editor"),
                     scene=scene_named("desk"))
def compiled():
    return {plain.__qualname__: len(made.signatures) for made, plain in jit._KERNELS}
before = compiled()
for _ in range(3):  # held (the trackers), then bilateral control with the editor held
    engine.tick()
engine.handle(c.SetMode(c.Mode.RECORD))
hand = engine.arms["leader"].hand_pose()[0]
engine.handle(c.SetHandTarget("leader", tuple(hand + [0.0, 0.001, 0.0])))
for _ in range(3):
    engine.tick()
assert engine.controller is not None, (engine.mode, engine.phase)
engine.discard("test over")
after = compiled()
print({k: (before.get(k), v) for k, v in after.items() if v != before.get(k)})
"""


def test_the_loops_first_ticks_compile_nothing(tmp_path):
    """Every kernel the loop runs was compiled (or loaded) with the very types it meets, before
    the first tick: one type missed (the profile's read-only model) made a 10-17 ms first tick,
    so a paced loop missed its first deadlines. Run in a fresh process: kernels compiled by
    other tests would hide it."""
    out = subprocess.run(
        [sys.executable, "-c", FIRST_TICKS, str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, jit.ENV_SWITCH: "0"},
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip() == "{}", out.stdout
