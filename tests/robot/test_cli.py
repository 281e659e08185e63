"""The entry point's contract: --version, info's last line, one-line errors with exit 2."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys

import pytest

from retouch_console import __version__
from retouch_console.cli import main
from retouch_console.errors import ConfigError
from retouch_console.robot import load_robot, robot_dir
from retouch_console.robot.description import load_urdf


def test_version(capsys):
    with pytest.raises(SystemExit) as info:
        main(["--version"])
    assert info.value.code == 0
    assert capsys.readouterr().out.strip() == f"retouch-console {__version__}"


def test_info_ends_with_joint_count_and_measured_mass(capsys):
    assert main(["info"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"crane_x7: 8 joints, mass \d+\.\d{3} kg", lines[-1])
    assert lines[-1] == "crane_x7: 8 joints, mass 1.818 kg"
    assert any("elbow" in line and "-159.0" in line for line in lines)


def test_broken_configuration_is_one_error_line_and_status_2(tmp_path):
    shutil.copytree(robot_dir("crane_x7"), tmp_path / "crane_x7")
    toml = tmp_path / "crane_x7" / "robot.toml"
    toml.write_text(toml.read_text().replace("[safety]", "[safety"))
    result = subprocess.run(
        [sys.executable, "-m", "retouch_console.cli", "info"],
        capture_output=True,
        text=True,
        env={"RETOUCH_ROBOTS_DIR": str(tmp_path), "PATH": "/usr/bin:/bin"},
    )
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"error: {toml}: not valid TOML")


def test_malformed_urdf_is_a_one_line_error(tmp_path):
    shutil.copytree(robot_dir("crane_x7"), tmp_path / "crane_x7")
    config = load_robot(directory=tmp_path / "crane_x7")
    config.urdf_path.write_text(config.urdf_path.read_text()[:900])
    with pytest.raises(ConfigError, match=r"crane_x7.urdf: not a valid URDF") as info:
        load_urdf(config)
    assert "\n" not in str(info.value)
    config.urdf_path.unlink()
    with pytest.raises(ConfigError, match="crane_x7.urdf: file not found"):
        load_urdf(config)
