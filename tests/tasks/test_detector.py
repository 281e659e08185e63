"""The success detector on constructed tube poses."""

import math

import numpy as np
import pytest

from retouch_console.backend.tasks import detector
from retouch_console.backend.tasks.detector import TubePose, judge


def standing(task, xy, bottom=0.0, tilt_deg=0.0, toward=(1.0, 0.0)) -> TubePose:
    """A tube whose bottom point is at ``bottom`` [m], tilted about its bottom's centre."""
    t = math.radians(tilt_deg)
    u = np.array([toward[0], toward[1], 0.0]) / np.hypot(*toward)
    axis = np.array([0.0, 0.0, 1.0]) * math.cos(t) + u * math.sin(t)
    half = task.tube_length / 2.0 - task.tube_radius
    bottom_center = np.array([xy[0], xy[1], bottom + task.tube_radius])
    return TubePose(bottom_center + half * axis, axis)


def test_seated_upright_in_target_is_success(task):
    v = judge(task, standing(task, task.target_xy()), lifted=True)
    assert v.outcome == detector.SUCCESS
    assert v.bottom_height == pytest.approx(0.0, abs=1e-9)
    assert v.offset == pytest.approx(0.0, abs=1e-9)


def test_tilted_in_target_is_inserted_at_an_angle(task):
    tilt = math.degrees(task.max_tilt) + 1.0
    v = judge(task, standing(task, task.target_xy(), tilt_deg=tilt), lifted=True)
    assert v.outcome == detector.AT_AN_ANGLE
    assert math.degrees(v.tilt) == pytest.approx(tilt)


def test_slight_tilt_within_threshold_succeeds(task):
    tilt = math.degrees(task.max_tilt) - 0.5
    assert judge(task, standing(task, task.target_xy(), tilt_deg=tilt), lifted=True).success


def test_hanging_in_top_plate_is_not_inserted(task):
    pose = standing(task, task.target_xy(), bottom=task.seat_height + 0.01)
    assert judge(task, pose, lifted=True).outcome == detector.NOT_INSERTED


def test_beside_the_hole_on_the_rack_is_wrong_position(task):
    beside = task.target_xy() + np.array([0.0, task.hole_diameter])
    v = judge(task, standing(task, beside, bottom=task.rack_height), lifted=True)
    assert v.outcome == detector.WRONG_POSITION
    assert v.offset == pytest.approx(task.hole_diameter)


def test_neighbour_hole_is_wrong_position(task):
    neighbour = task.hole_centers(task.target_rack)[(task.target_hole + 1) % task.holes]
    v = judge(task, standing(task, neighbour), lifted=True)
    assert v.outcome == detector.WRONG_POSITION
    assert v.hole is not None and v.hole != f"{task.target_rack}{task.target_hole}"


def test_lying_tube_is_dropped(task):
    pose = TubePose(np.array([0.2, 0.0, task.tube_radius]), np.array([1.0, 0.0, 0.0]))
    assert judge(task, pose, lifted=True).outcome == detector.DROPPED


def test_never_lifted_is_missed_even_if_upright(task):
    assert judge(task, standing(task, task.start_xy()), lifted=False).outcome == detector.MISSED


def test_back_in_start_hole_is_wrong_position(task):
    assert judge(task, standing(task, task.start_xy()), lifted=True).outcome == detector.WRONG_POSITION


def test_axis_sign_does_not_matter(task):
    pose = standing(task, task.target_xy(), tilt_deg=1.0)
    flipped = TubePose(pose.center, -pose.axis)
    assert judge(task, flipped, lifted=True) == judge(task, pose, lifted=True)
