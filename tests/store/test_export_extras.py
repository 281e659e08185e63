"""The ``[lerobot]`` extra as pip reads it, and export-lerobot's line when LeRobot ≥ 0.6 lacks
its ``[dataset]`` extra: both without LeRobot installed (the LeRobot round trip is in
test_export_lerobot.py)."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

from packaging.requirements import Requirement
from packaging.version import Version

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.export_lerobot import DATASET_EXTRA
from retouch_console.tools.synthetic import synthetic_recording

ROOT = Path(__file__).resolve().parents[2]
#: What LeRobot 0.6 and 0.7 raise on importing lerobot.datasets without their "dataset" extra
#: (lerobot/utils/import_utils.py, require_package).
LEROBOT_07_MESSAGE = (
    "'datasets' is required but not installed. Install it with: pip install 'lerobot[dataset]'"
    " (or uv pip install 'lerobot[dataset]')"
)


def _lerobot_requirements(python: str) -> list[Requirement]:
    """The extra's requirements that apply on ``python`` (e.g. "3.12")."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    applying = [Requirement(text) for text in project["optional-dependencies"]["lerobot"]]
    return [r for r in applying if r.marker is None or r.marker.evaluate({"python_version": python})]


def test_extra_asks_for_lerobots_dataset_stack_on_every_python():
    # 3.11: LeRobot's last line for it (0.4.x), whose own requirements hold datasets, pyarrow, av.
    (old,) = _lerobot_requirements("3.11")
    assert old.name == "lerobot" and not old.extras
    assert Version("0.4.4") in old.specifier and Version("0.5.0") not in old.specifier
    # ≥ 3.12 pip resolves the newest LeRobot (0.7.1 today), whose dataset stack is its extra.
    for python in ("3.12", "3.13"):
        (new,) = _lerobot_requirements(python)
        assert new.name == "lerobot" and new.extras == {DATASET_EXTRA}
        assert all(Version(v) in new.specifier for v in ("0.6.0", "0.6.1", "0.7.1"))
        assert Version("0.5.1") not in new.specifier  # no "dataset" extra before 0.6
        assert Version("0.8.0") not in new.specifier  # not checked against the export yet


def _stub_lerobot(site: Path, version: str) -> None:
    """An installed LeRobot ``version`` (metadata with its extras) whose ``lerobot.datasets``
    raises what LeRobot 0.7 raises without its dataset stack."""
    (site / "lerobot/datasets").mkdir(parents=True)
    (site / "lerobot/__init__.py").write_text("")
    (site / "lerobot/datasets/__init__.py").write_text(f"raise ImportError({LEROBOT_07_MESSAGE!r})\n")
    info = site / f"lerobot-{version}.dist-info"
    info.mkdir()
    extras = "".join(f"Provides-Extra: {e}\n" for e in ("dataset", "training"))
    (info / "METADATA").write_text(f"Metadata-Version: 2.4\nName: lerobot\nVersion: {version}\n{extras}")


def test_lerobot_without_its_dataset_extra_says_so_and_how_to_fix_it(tmp_path):
    store = RecordingStore(tmp_path / "data")
    meta = RecordingMeta(robot="crane_x7", backend="simulation", controller="bilateral", outcome="success")
    name = store.save(synthetic_recording(100, seed=1, meta=meta, joint_names=("j1", "j2")), "t")
    site = tmp_path / "site"
    _stub_lerobot(site, "0.7.1")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(site), str(ROOT)])}
    argv = ["-m", "retouch_console.cli", "export-lerobot", name, "--out", str(tmp_path / "ds")]
    argv += ["--data-dir", str(store.root)]
    done = subprocess.run([sys.executable, *argv], capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 2
    assert done.stderr == (
        f"error: export-lerobot cannot import LeRobot 0.7.1's dataset module ({LEROBOT_07_MESSAGE}):"
        " pip install 'lerobot[dataset]==0.7.1'\n"
    )
    assert "not installed: pip install 'retouch-console" not in done.stderr  # the old, wrong cause
    assert not (tmp_path / "ds").exists()
