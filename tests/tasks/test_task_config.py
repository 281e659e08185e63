"""The task file: its numbers, and one-line errors for broken copies."""

import pytest

from retouch_console.backend.tasks.task_config import TASK_FILE, load_task
from retouch_console.errors import ConfigError


def test_paper_geometry(task):
    assert task.hole_diameter == pytest.approx(0.019)
    assert task.rack_height == pytest.approx(0.094)
    assert 2 * task.tube_radius == pytest.approx(0.018)
    assert task.tube_length == pytest.approx(0.180)
    assert task.clearance == pytest.approx(0.0005)
    assert 0.002 <= task.tube_mass <= 0.012


def test_target_and_start_are_different_racks(task):
    assert task.start_rack != task.target_rack
    assert task.hole_centers(task.target_rack).shape == (task.holes, 2)


def test_missing_file_is_one_line_error(tmp_path):
    with pytest.raises(ConfigError, match="file not found"):
        load_task(tmp_path / "none.toml")


def test_tube_wider_than_hole_is_refused(tmp_path):
    text = TASK_FILE.read_text().replace("radius = 0.009 ", "radius = 0.0096 ")
    path = tmp_path / "task.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="thinner than the hole"):
        load_task(path)
