"""Varied takes (``record --seed``): two seeds give different takes, the same seed the same take
bit for bit, every draw stays within ``[takes]`` and the varied script within the planned joint
velocity; no seed is the nominal take."""

from __future__ import annotations

import contextlib
import io

import mujoco
import numpy as np
import pytest

from retouch_console.backend.runtime.headless import SCRIPTS, make_engine
from retouch_console.backend.store import RecordingStore
from retouch_console.backend.store.cameras import camera_streams
from retouch_console.backend.tasks.scene import TUBE_BODY
from retouch_console.backend.tasks.takes import (
    draw_variation,
    planned_peaks,
    varied_minimum_seconds,
    varied_scene,
    varied_script,
)
from retouch_console.backend.tasks.task_config import load_take_bounds
from retouch_console.cli import main
from retouch_console.errors import ConfigError

SCRIPT, SECONDS = "reach", 1.5  # a varied reach needs ≥ 1.4 s (varied_minimum_seconds)


def _record(folder, *argv) -> tuple[int, str, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        status = main(
            ["record", "--script", SCRIPT, "--seconds", f"{SECONDS:g}", "--data-dir", str(folder)]
            + ["--no-progress", *argv]
        )
    text = out.getvalue()
    return status, text, text.split("saved '")[1].split("'")[0] if "saved '" in text else ""


@pytest.fixture(scope="module")
def bounds():
    return load_take_bounds()


@pytest.fixture(scope="module")
def takes(tmp_path_factory):
    """Takes of seeds 7, 7 and 8 (with the scene camera) and one without a seed: (status,
    output, recording, its camera streams) each."""
    folder = tmp_path_factory.mktemp("varied-takes")
    store = RecordingStore(folder)
    out = {}
    cams = ["--cameras", "scene"]
    for key, argv in (
        ("7", ["--seed", "7", *cams]),
        ("7 again", ["--seed", "7", *cams]),
        ("8", ["--seed", "8", *cams]),
        ("none", []),
    ):
        status, text, name = _record(folder, *argv)
        rec = store.load(name) if name else None
        out[key] = (status, text, rec, camera_streams(store.path(name)) if name else {})
    return out


def _arrays(rec) -> dict[str, np.ndarray]:
    return {k: v for k, v in rec.arrays().items() if k != "time"}


def test_two_seeds_give_different_takes_and_one_seed_the_same(takes):
    for status, text, rec, _ in takes.values():
        assert status == 0 and rec is not None, text
    a, again, b = (takes[k][2] for k in ("7", "7 again", "8"))
    for key, values in _arrays(a).items():
        np.testing.assert_array_equal(values, _arrays(again)[key], err_msg=key)
    # before, the encoders' noise was 0 and nothing else was seeded: seed 8 repeated seed 7
    for unit in ("leader", "follower"):
        moved = np.abs(a.units[unit].angle - b.units[unit].angle).max()
        assert moved > 5e-3, f"{unit}: seeds 7 and 8 differ by only {moved:g} rad"


def test_two_seeds_give_different_frames_and_one_seed_the_same(takes):
    if "cameras off:" in takes["7"][1]:
        pytest.skip(takes["7"][1].split("cameras off:")[1].splitlines()[0].strip())
    a, again, b = (takes[k][3]["scene"] for k in ("7", "7 again", "8"))
    np.testing.assert_array_equal(a.time, again.time)
    index = np.arange(len(a.time))
    frames = {k: np.concatenate(list(s.frames(index))) for k, s in (("a", a), ("again", again), ("b", b))}
    np.testing.assert_array_equal(frames["a"], frames["again"])
    last = min(len(a.time), len(b.time)) - 1
    middle = last // 2  # the hand is out in the loop: where the seeds' paths differ
    diff = np.abs(frames["a"][middle].astype(int) - frames["b"][middle]).mean()
    assert diff > 0.05, f"seeds 7 and 8 give the same frame at {a.time[middle]:.2f} s"


def test_the_seed_and_its_variation_are_printed(takes, bounds):
    text = takes["7"][1]
    line = next(t for t in text.splitlines() if t.startswith("seed 7:"))
    assert f"encoder noise {bounds.noise_std * 1e3:g} mrad" in line and "start pause" in line
    assert "seed: none (the nominal take" in takes["none"][1]


def test_a_varied_take_stays_within_the_velocity_limit(takes, config):
    """The recorded joints, not only the plan: below the safety monitor's limit, no safe stop."""
    for key in ("7", "8"):
        status, text, rec, _ = takes[key]
        assert "safe stop" not in text
        for unit in ("leader", "follower"):
            assert np.abs(rec.units[unit].velocity).max() < config.safety.velocity_limit


def test_every_variation_stays_within_its_bounds(bounds):
    k = len(SCRIPTS["press"][0])
    for seed in range(500):
        v = draw_variation(seed, bounds, k)
        assert v.noise_std == bounds.noise_std
        assert v.waypoint_offsets.shape == (k, 3)
        assert np.abs(v.waypoint_offsets).max() <= bounds.waypoint_jitter
        assert not v.waypoint_offsets[[0, -1]].any()  # starts and ends where the hand starts
        assert np.abs(v.segment_factors - 1.0).max() <= bounds.timing_jitter
        assert 0.0 <= v.start_pause <= bounds.start_pause
        assert max(abs(x) for x in v.tube_offset) <= bounds.tube_offset
    assert draw_variation(3, bounds, k).start_pause == draw_variation(3, bounds, k).start_pause


@pytest.fixture(scope="module")
def planning(config):
    """The leader's hand at the start pose and the planned velocity record uses."""
    engine = make_engine(config, None, ("leader", "follower"))
    leader = engine.arms["leader"]
    arm = [i for i in range(config.n_joints) if i != config.gripper_index]
    limit = np.minimum(config.velocity_limit, config.safety.velocity_limit)[arm]
    planned = limit * config.safety.scripted_velocity_fraction
    return leader.hand_pose()[0], leader.hand_jacobian()[:3, arm], planned


@pytest.mark.parametrize("name", sorted(SCRIPTS))
def test_the_shortest_varied_take_keeps_every_seed_within_the_planned_velocity(name, bounds, planning):
    start, jacobian, limit = planning
    shortest = varied_minimum_seconds(name, jacobian, limit, bounds)
    worst = 0.0
    for seed in range(300):
        v = draw_variation(seed, bounds, len(SCRIPTS[name][0]))
        script = varied_script(
            name, start, shortest, v, jacobian=jacobian, velocity_limit=limit, bounds=bounds
        )
        assert script.times[0] == pytest.approx(v.start_pause) and script.duration == shortest
        np.testing.assert_allclose(script.positions[[0, -1]], [start, start])
        durations = np.diff(script.times)
        nominal = np.diff(SCRIPTS[name][0]) * (shortest - v.start_pause)
        tau = bounds.timing_jitter  # each share × f_i / Σ share_j f_j, every f within 1 ± τ
        assert np.all(np.abs(durations / nominal - 1) <= 2 * tau / (1 - tau))
        peaks = planned_peaks(durations, np.diff(script.positions, axis=0), jacobian)
        worst = max(worst, float((peaks / limit).max()))
    assert worst <= 1.0


def test_a_take_too_short_for_every_seed_is_refused(tmp_path, planning, bounds):
    start, jacobian, limit = planning
    shortest = varied_minimum_seconds("press", jacobian, limit, bounds)
    with pytest.raises(ConfigError, match="a varied 'press' take"):
        varied_script(
            "press",
            start,
            shortest - 0.01,
            draw_variation(1, bounds, 7),
            jacobian=jacobian,
            velocity_limit=limit,
            bounds=bounds,
        )


def test_the_tube_scene_moves_the_tube_by_the_seed(config, bounds):
    def tube_xy(builder) -> np.ndarray:
        model = builder(config).compile()
        return model.body(TUBE_BODY).pos[:2].copy()

    v = draw_variation(5, bounds, 7)
    moved = tube_xy(varied_scene("tube", v)) - tube_xy(varied_scene("tube", None))
    np.testing.assert_allclose(moved, v.tube_offset, atol=1e-12)
    assert np.abs(moved).max() > 0
    assert varied_scene("desk", v) is varied_scene("desk", None)  # nothing loose on the bare desk
    assert isinstance(varied_scene("tube", None)(config), mujoco.MjSpec)
