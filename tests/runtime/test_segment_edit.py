"""Segment ReTouch in the engine and from the command line: the α schedule per tick, the
splice, Stop inside a segment, α = 1 with nobody at the editor, every refusal."""

from __future__ import annotations

import numpy as np
import pytest
from runtime_helpers import make_engine, run, sideways_script

from retouch_console.backend.runtime import commands as c
from retouch_console.backend.runtime.commands import Mode
from retouch_console.backend.runtime.engine import RUN
from retouch_console.backend.runtime.headless import record_take, replay


@pytest.fixture(scope="module")
def take(config, params, tmp_path_factory):
    """A 3 s bilateral take (the leader's hand moves sideways and back) and its store."""
    from retouch_console.backend.store import RecordingStore

    store = RecordingStore(tmp_path_factory.mktemp("segment") / "data")
    engine = make_engine(config, params, store, units=("leader", "follower"))
    summary = record_take(engine, sideways_script(engine.arms["leader"], 0.04, 1.2, 0.3), 3.0)
    return store, summary.name


def _engine(config, params, store):
    return make_engine(config, params, store, units=("follower", "editor"))


def _edit(config, params, store, name, segment, alpha=0.0, push=None):
    engine = _engine(config, params, store)
    summary = replay(engine, Mode.RETOUCH, store.load(name), name, alpha=alpha, push=push, segment=segment)
    assert summary.safety is None
    return engine, store.load(summary.name)


def test_an_alpha_0_edit_at_x1_reproduces_the_parent_and_keeps_the_rest_bit_for_bit(config, params, take):
    store, name = take
    parent = store.load(name)
    segment = c.SetSegment(1.0, 2.0, 1.0, 0.3)
    _, child = _edit(config, params, store, name, segment)
    i0, i1 = int(0.5 * 500), int(2.5 * 500) + 1
    for key, values in parent.arrays().items():
        np.testing.assert_array_equal(child.arrays()[key][:i0], values[:i0], err_msg=key)
        np.testing.assert_array_equal(child.arrays()[key][i1:], values[i1:], err_msg=key)
    # α = 0: the command is the recording's own (the leader replays it); the follower is within
    # the motion copy's own tracking of it
    np.testing.assert_allclose(child.command.angle, parent.command.angle, atol=1e-12)
    copy = replay(_engine(config, params, store), Mode.PLAY, parent, name)
    inside = slice(i0, i1)
    error = np.sqrt(np.mean((child.follower.angle[inside] - parent.command.angle[inside]) ** 2, axis=0))
    assert (error <= 2 * copy.tracking_rms + 2e-3).all()
    assert child.meta.segment == (1.0, 2.0) and child.meta.parent == name
    assert child.edited[i0:i1].any() and not child.edited[:i0].any()


def test_a_segment_edited_at_half_speed_keeps_the_parents_duration_and_alpha_rises_and_falls(
    config, params, take
):
    store, name = take
    parent = store.load(name)
    engine, child = _edit(
        config,
        params,
        store,
        name,
        c.SetSegment(1.0, 2.0, 0.5, 0.3),
        alpha=0.6,
        push=(np.array([0, 3.0, 0]), 1.2, 1.8),
    )
    assert child.n_samples == parent.n_samples
    assert child.meta.edit_speed == 0.5
    t = child.time
    assert child.alpha[(t < 1.0) | (t > 2.0)].max() == 0.0
    assert child.alpha[(t > 1.3) & (t < 1.7)].min() == pytest.approx(0.6)
    # the push moved the edited command, and the splice is continuous at both borders
    assert np.abs(child.command.angle - parent.command.angle).max() > 1e-3
    # continuity in angle, velocity and force command: across each window border no step larger
    # than the parent's own largest step there, plus β one row in times the edit's difference
    # (≈ 4e-5 of it for a 0.5 s roll; see docs/time-domain-editing.md)
    for signal in ("angle", "velocity", "torque"):
        new, old = getattr(child.command, signal), getattr(parent.command, signal)
        step, own = np.abs(np.diff(new, axis=0)).max(axis=1), np.abs(np.diff(old, axis=0)).max(axis=1)
        diff = np.abs(new - old).max()
        for border in (int(0.5 * 500), int(2.5 * 500)):
            around = slice(border - 2, border + 2)
            assert step[around].max() <= own[around].max() + 1e-4 * diff + 1e-9, signal


def test_stop_inside_the_segment_lets_alpha_fall_then_splices(config, params, take):
    store, name = take
    engine = _engine(config, params, store)
    engine.use_recording(store.load(name), name)
    engine.handle(c.SetAlpha(0.5))
    engine.handle(c.SetSegment(0.8, 2.4, 1.0, 0.2))
    engine.handle(c.SetMode(Mode.RETOUCH))
    while not (engine.phase == RUN and engine.recording_time >= 1.5):
        engine.tick()
    assert engine.controller.alpha == pytest.approx(0.5)
    text = engine.handle(c.Stop())
    assert "α falls" in text and "spliced" in text
    run(engine, 1.5)
    assert engine.mode == Mode.IDLE
    child = store.load(engine.last_saved)
    assert child.meta.segment[1] == pytest.approx(1.5 + 0.2, abs=0.01)  # the segment ends where α reached 0
    assert child.alpha[child.time > 1.71].max() == 0.0
    assert child.n_samples == store.load(name).n_samples


def test_stop_before_the_segment_and_a_second_stop_discard(config, params, take):
    store, name = take
    before = set(store.names())
    for stops in (1, 2):
        engine = _engine(config, params, store)
        engine.use_recording(store.load(name), name)
        engine.handle(c.SetSegment(1.5, 2.5, 1.0, 0.2))
        engine.handle(c.SetMode(Mode.RETOUCH))
        while not (engine.phase == RUN and engine.recording_time >= (1.2 if stops == 1 else 2.0)):
            engine.tick()
        for _ in range(stops):
            text = engine.handle(c.Stop())
        assert "discarded" in text and engine.mode == Mode.IDLE
    assert set(store.names()) == before  # nothing saved, nothing half-done


def test_a_safe_stop_inside_a_segment_discards_it(config, params, take):
    store, name = take
    before = set(store.names())
    engine = _engine(config, params, store)
    engine.use_recording(store.load(name), name)
    engine.handle(c.SetSegment(1.0, 2.0))
    engine.handle(c.SetMode(Mode.RETOUCH))
    while not (engine.phase == RUN and engine.recording_time >= 1.4):
        engine.tick()
    engine.trip("test fault")
    assert "discarded" in engine.message
    assert set(store.names()) == before


def test_alpha_1_with_nobody_at_the_editor_holds_it_on_the_recording(config, params, take):
    store, name = take
    engine, child = _edit(config, params, store, name, c.SetSegment(0.5, 2.5, 1.0, 0.3), alpha=1.0)
    assert engine.safety.reason is None
    assert child.alpha.max() == pytest.approx(1.0)
    parent = store.load(name)
    # the virtual hand kept the pair on the recorded motion: the re-demonstration stays near it
    assert np.abs(child.command.angle - parent.command.angle)[:, :7].max() < 0.1
    assert engine.rig.hands["editor"].target is None  # let go afterwards


def test_a_segment_change_is_refused_while_editing(config, params, take):
    store, name = take
    engine = _engine(config, params, store)
    engine.use_recording(store.load(name), name)
    with pytest.raises(Exception, match="outside the recording"):
        engine.handle(c.SetSegment(2.0, 9.0))
    engine.handle(c.SetSegment(1.0, 2.0))
    engine.handle(c.SetMode(Mode.RETOUCH))
    with pytest.raises(Exception, match="stop first"):
        engine.handle(c.SetSegment(0.5, 1.0))


def test_cli_retouch_of_a_segment_and_retime(take, capsys):
    from retouch_console.cli import main

    store, name = take
    common = ["--data-dir", str(store.root)]
    assert (
        main(
            [
                "retouch",
                name,
                "--segment",
                "1-2",
                "--edit-speed",
                "0.5",
                "--alpha",
                "0.5",
                "--no-progress",
                *common,
            ]
        )
        == 0
    )
    out = capsys.readouterr().out
    assert out.startswith("retouched: saved '")
    assert main(["retime", name, "--profile", "0-1:2,1.5-2.5:0.5", *common]) == 0
    out = capsys.readouterr().out
    assert out.startswith("re-timed: saved '")
    timed = store.load(out.split("'")[1])
    assert timed.meta.speed_profile == "0-1:2,1.5-2.5:0.5" and (np.diff(timed.source_time) > 0).all()


@pytest.mark.parametrize(
    "argv",
    [
        ["retouch", "{name}", "--segment", "2-9", "--alpha", "0.5"],
        ["retouch", "{name}", "--segment", "2-1", "--alpha", "0.5"],
        ["retouch", "{name}", "--segment", "1-2", "--edit-speed", "0", "--alpha", "0.5"],
        ["retouch", "{name}", "--segment", "1-2", "--edit-speed", "-1", "--alpha", "0.5"],
        ["retouch", "{name}", "--segment", "1-2", "--edit-speed", "nan", "--alpha", "0.5"],
        ["retouch", "{name}", "--segment", "1-2", "--alpha", "1.5"],
        ["retouch", "{name}", "--segment", "1-2", "--alpha", "-0.5"],
        ["retouch", "{name}", "--segment", "one-two", "--alpha", "0.5"],
        ["retouch", "{name}", "--edit-speed", "0.5", "--alpha", "0.5"],
        ["retime", "{name}", "--profile", "0-1:2,0.5-2:3"],
        ["retime", "{name}", "--profile", "1-2:2,0-0.5:3"],
        ["retime", "{name}", "--profile", "0-1:0"],
        ["retime", "{name}", "--profile", "0-1:inf"],
        ["retime", "{name}", "--profile", "2-1:2"],
        ["retime", "{name}", "--profile", "0-9:2"],
    ],
)
def test_cli_refuses_bad_input_before_any_work(take, capsys, argv):
    from retouch_console.cli import main

    store, name = take
    before = set(store.names())
    assert main([a.format(name=name) for a in argv] + ["--data-dir", str(store.root)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert set(store.names()) == before


def test_a_lead_in_plays_from_the_start_at_x1_and_splices_only_the_window(config, params, take):
    store, name = take
    parent = store.load(name)
    engine, child = _edit(
        config,
        params,
        store,
        name,
        c.SetSegment(1.5, 2.2, 0.5, 0.2, lead_in=True),
        alpha=0.5,
        push=(np.array([0, 3.0, 0]), 1.6, 2.1),
    )
    i0 = int(1.0 * 500)
    for key, values in parent.arrays().items():
        np.testing.assert_array_equal(child.arrays()[key][:i0], values[:i0], err_msg=key)
    assert child.n_samples == parent.n_samples and child.edited[i0:].any() and not child.edited[:i0].any()
    assert np.abs(child.command.angle - parent.command.angle).max() > 1e-3
