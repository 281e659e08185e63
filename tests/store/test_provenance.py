"""Provenance of derived recordings: /source_time, /edited, the lineage; old files still load."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from retouch_console.backend.edits.segment import Segment
from retouch_console.backend.edits.speed_up import speed_up
from retouch_console.backend.edits.time_warp import SpeedProfile
from retouch_console.backend.store import CommandTrack, Recording, UnitTrack
from retouch_console.errors import RecordingError
from retouch_console.tools.synthetic import synthetic_recording

RATE = 500.0


def segment_take(
    parent: Recording, seg: Segment, *, offset: float = 0.0, rows: int | None = None
) -> Recording:
    """What a segment ReTouch records, made by hand: the parent's window replayed at the edit
    speed (leader, follower and editor all the replayed command, + ``offset`` on the follower's
    and the command's angle where α acts), α per tick from the schedule, source_time per row."""
    period = 1 / parent.rate
    i0, i1 = seg.window_rows(parent.n_samples, period)
    c = parent.command

    def window(values, velocity):
        return speed_up(values[i0:i1], seg.edit_speed, velocity=velocity)

    angle, velocity, torque = window(c.angle, False), window(c.velocity, True), window(c.torque, False)
    n = len(angle) if rows is None else rows
    source = parent.time[i0] + np.arange(n) * seg.edit_speed * period
    alpha = seg.alpha_at(source - parent.time[0])
    edited_angle = angle[:n] + offset * (alpha > 0)[:, None]
    zeros = np.zeros_like(angle[:n])
    track = UnitTrack(edited_angle, velocity[:n], torque[:n], zeros)
    units = {
        "leader": UnitTrack(angle[:n], velocity[:n], torque[:n], zeros),
        "follower": track,
        "editor": track,
    }
    meta = parent.meta.with_(
        operation="retouched",
        controller="retouch",
        parent=parent.meta.name,
        alpha=seg.alpha,
        segment=(seg.start, seg.end),
        edit_speed=seg.edit_speed,
        blend=seg.blend,
        pre_roll=seg.pre,
        post_roll=seg.post,
        name=None,
    )
    command = CommandTrack(edited_angle, velocity[:n], torque[:n])
    return Recording(
        np.arange(n) * period, parent.rate, parent.joint_names, units, command, meta, alpha, source
    )


@pytest.fixture
def parent(store) -> Recording:
    name = store.save(synthetic_recording(int(8 * RATE), units=("leader", "follower"), seed=4), "take")
    return store.load(name)


def test_a_splice_keeps_the_parent_outside_its_window_bit_for_bit(store, parent):
    seg = Segment(3.0, 4.0, edit_speed=0.5, blend=0.3, alpha=1.0)
    child = store.load(store.splice_take(segment_take(parent, seg, offset=0.05)))
    i0, i1 = seg.window_rows(parent.n_samples, 1 / RATE)
    assert child.n_samples == parent.n_samples  # an edit at ×0.5, mapped back: the parent's duration
    for key, values in parent.arrays().items():
        np.testing.assert_array_equal(child.arrays()[key][:i0], values[:i0], err_msg=key)
        np.testing.assert_array_equal(child.arrays()[key][i1:], values[i1:], err_msg=key)
    inside = (child.time >= seg.start + seg.ramp) & (child.time <= seg.end - seg.ramp)
    np.testing.assert_allclose(child.command.angle[inside], parent.command.angle[inside] + 0.05, atol=1e-9)
    np.testing.assert_array_equal(child.units["leader"].angle, parent.units["leader"].angle)
    assert child.edited[i0:i1].any() and not child.edited[:i0].any() and not child.edited[i1:].any()
    np.testing.assert_array_equal(child.source_time, parent.time)
    assert child.alpha.max() == pytest.approx(1.0) and (child.alpha[~child.edited] == 0).all()
    m = child.meta
    assert (m.segment, m.edit_speed, m.blend, m.operation, m.parent) == (
        (3.0, 4.0),
        0.5,
        0.3,
        "retouched",
        "take",
    )
    assert "raised cosine" in m.alpha_schedule


def test_a_take_stopped_inside_its_segment_is_spliced_over_what_it_covers(store, parent):
    seg = Segment(3.0, 5.0, edit_speed=1.0, blend=0.3, alpha=0.6)
    full = segment_take(parent, seg)
    cut = int((4.0 + seg.post - (seg.start - seg.pre)) * RATE)  # α fell by 4.0 s, then the post-roll
    take = segment_take(parent, Segment(3.0, 4.0 - 1e-9 + 0.0, 1.0, 0.3, alpha=0.6), rows=cut)
    take = Recording(
        take.time,
        take.rate,
        take.joint_names,
        take.units,
        take.command,
        full.meta,
        take.alpha,
        take.source_time,
    )
    child = store.load(store.splice_take(take))
    assert child.meta.segment[1] == pytest.approx(4.0, abs=0.01)
    assert not child.edited[int(4.6 * RATE) :].any()
    # a take whose α was still on where the splice fades out is refused, not truncated
    with pytest.raises(RecordingError, match="not 0 where the splice fades"):
        store.splice_take(
            Recording(
                full.time[:cut],
                RATE,
                full.joint_names,
                {u: UnitTrack(*(v[:cut] for v in t.signals().values())) for u, t in full.units.items()},
                CommandTrack(*(v[:cut] for v in full.command.signals().values())),
                full.meta,
                full.alpha[:cut],
                full.source_time[:cut],
            )
        )


def test_a_retime_follows_its_profile_and_keeps_source_time_monotone(store, parent):
    profile = SpeedProfile.parse("0-3:4,3-5:1.5", border=0.25)
    child = store.load(store.retime("take", profile))
    expected = 3 / 4 + 2 / 1.5 + 3  # seconds
    assert child.duration == pytest.approx(expected, abs=0.1)
    assert (np.diff(child.source_time) > 0).all()
    assert child.source_time[0] == 0 and child.source_time[-1] <= parent.time[-1]
    k = np.diff(child.source_time) * RATE
    assert k[: int(0.5 * RATE)].mean() == pytest.approx(4, rel=0.01)
    assert k[-int(0.5 * RATE) :].mean() == pytest.approx(1, rel=0.01)
    assert child.meta.operation == "re-timed" and child.meta.speed_profile == "0-3:4,3-5:1.5"
    assert child.meta.speed_factor == pytest.approx(parent.duration / child.duration, rel=1e-3)


def test_a_chain_of_three_edits_keeps_its_lineage(store, parent):
    first = store.splice_take(segment_take(parent, Segment(2.0, 3.0, 0.5, 0.2, alpha=0.5), offset=0.01))
    second_parent = store.load(first)
    second = store.splice_take(
        segment_take(second_parent, Segment(5.0, 6.0, 2.0, 0.2, alpha=1.0), offset=0.02)
    )
    third = store.retime(second, SpeedProfile.parse("0-4:3"))
    last = store.load(third)
    steps = last.meta.history()
    assert [s["operation"] for s in steps] == ["recorded", "retouched", "retouched"]
    assert [s["name"] for s in steps] == ["take", first, second]
    assert steps[1]["segment"] == [2.0, 3.0] and steps[1]["edit_speed"] == 0.5
    assert steps[2]["segment"] == [5.0, 6.0] and steps[2]["edit_speed"] == 2.0
    assert last.meta.speed_profile == "0-4:3" and last.meta.parent == second
    # both edits' rows stay marked through the re-timing
    assert last.edited.any()
    edited_source = last.source_time[last.edited]
    assert ((edited_source > 1.0) & (edited_source < 7.0)).all()
    json.loads(last.meta.lineage)  # plain JSON, readable without this software


def test_old_files_without_provenance_still_load(store, tmp_path, parent):
    path = tmp_path / "data" / "old.h5"
    path.write_bytes(store.path("take").read_bytes())
    with h5py.File(path, "r+") as f:
        for key in ("source_time", "edited"):
            assert key not in f  # an original has none
    old = store.load("old")
    assert old.source_time is None and old.edited is None and old.meta.history() == []


@pytest.mark.parametrize(
    "key, value, problem",
    [
        ("source_time", lambda n: np.r_[np.arange(n - 1), 0.0], "monotone"),
        ("edited", lambda n: np.full(n, 2, dtype=np.uint8), "only 0 and 1"),
        ("source_time", lambda n: np.full(n - 1, 1.0), "shape"),
    ],
)
def test_bad_provenance_is_refused(store, tmp_path, parent, key, value, problem):
    path = tmp_path / "data" / f"bad-{key}.h5"
    path.write_bytes(store.path("take").read_bytes())
    with h5py.File(path, "r+") as f:
        f[key] = value(parent.n_samples)
    with pytest.raises(RecordingError, match=problem):
        store.load(path.stem)


def test_inspect_shows_the_edit_and_its_history(store, parent):
    name = store.splice_take(segment_take(parent, Segment(2.0, 3.0, 0.5, 0.2, alpha=0.5), offset=0.01))
    text = "\n".join(store.inspect(store.retime(name, SpeedProfile.parse("0-2:2"))))
    assert "profile     0-2:2" in text and "history 2" in text and "segment [2, 3]" in text
