"""``retouch-console identify``: the command's wiring and its last line (a short dry run)."""

import re

from retouch_console.cli import main


def test_identify_sim_dry_run_ends_with_the_gravity_residual(capsys, config):
    before = config.profile_path("sim").read_text()
    assert main(["identify", "--sim", "--seconds", "6", "--no-dither", "--no-rfob", "--dry-run"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert re.fullmatch(r"gravity residual rms: \d+\.\d{3} N·m \(worst joint \d\)", lines[-1]), lines[-1]
    assert "dry run: nothing written" in lines
    assert config.profile_path("sim").read_text() == before


def test_identify_without_a_plant_is_refused(capsys):
    assert main(["identify"]) == 2
    assert "--sim" in capsys.readouterr().err
