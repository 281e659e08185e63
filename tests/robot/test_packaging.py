"""The description and configuration are found from an installed (non-editable) package too."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]


@pytest.mark.slow
def test_installed_wheel_finds_its_robot_files(tmp_path):
    pytest.importorskip("hatchling")
    subprocess.run(
        [
            sys.executable,
            "-m",
            "pip",
            "wheel",
            "--no-deps",
            "--no-build-isolation",
            "-q",
            "-w",
            tmp_path,
            REPO,
        ],
        check=True,
        capture_output=True,
    )
    (wheel,) = tmp_path.glob("retouch_console-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    assert "retouch_console/robots/crane_x7/robot.toml" in names
    assert "retouch_console/robots/crane_x7/crane_x7.urdf" in names
    assert "retouch_console/robots/crane_x7/profiles/paper.toml" in names

    site = tmp_path / "site"
    subprocess.run(
        [sys.executable, "-m", "pip", "install", "--no-deps", "-q", "--target", site, wheel],
        check=True,
        capture_output=True,
    )
    # Run from an unrelated folder so the checkout cannot be found by accident.
    env = {**os.environ, "PYTHONPATH": str(site)}
    env.pop("RETOUCH_ROBOTS_DIR", None)
    script = (
        "import retouch_console.robot as r; c = r.load_robot(); "
        "from retouch_console.robot.description import load_urdf; load_urdf(c); print(c.directory)"
    )
    out = subprocess.run(
        [sys.executable, "-c", script], cwd=tmp_path, env=env, check=True, capture_output=True, text=True
    ).stdout.strip()
    assert Path(out).resolve() == (site / "retouch_console" / "robots" / "crane_x7").resolve()
