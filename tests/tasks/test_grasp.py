"""Where the tube sits between the fingers."""

import pytest

from retouch_console.backend.tasks.grasp import FingerGeometry
from retouch_console.backend.tasks.plan import TransferPlan
from retouch_console.errors import ConfigError


def test_depth_and_angle_are_inverse(config, task):
    fingers = FingerGeometry.from_config(config)
    for angle in (0.12, 0.17, 0.3):
        depth = fingers.tube_depth(angle, task.tube_radius)
        assert fingers.angle_for_depth(depth, task.tube_radius) == pytest.approx(angle, abs=1e-6)


def test_wider_opening_holds_the_tube_nearer_the_hand(config, task):
    fingers = FingerGeometry.from_config(config)
    assert fingers.tube_depth(0.3, task.tube_radius) < fingers.tube_depth(0.15, task.tube_radius)


def test_plan_grasp_touches_inside_the_finger_faces(config, task):
    fingers = FingerGeometry.from_config(config)
    plan = TransferPlan(config, task)
    angle = fingers.angle_for_depth(plan.depth, task.tube_radius)
    along = fingers.contact_along_face(angle, task.tube_radius)
    assert fingers.face_z_min < along < fingers.face_z_max


def test_closed_fingers_hold_nothing(config, task):
    with pytest.raises(ConfigError):
        FingerGeometry.from_config(config).tube_depth(0.0, task.tube_radius)
