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


def test_identify_writes_the_users_profile_and_leaves_the_shipped_one(capsys, config, tmp_path, monkeypatch):
    """The identified profile goes to the user's folder, where the name 'sim' then finds it."""
    from retouch_console.backend.control.nominal import NominalModel
    from retouch_console.robot import load_robot

    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    shipped = config.shipped_profile_path("sim")
    before = shipped.read_bytes()
    argv = ["identify", "--sim", "--seconds", "4", "--no-dither", "--no-rfob", "--name", "sim"]
    assert main(argv) == 0
    written = tmp_path / "xdg" / "retouch-console" / "profiles" / "crane_x7" / "sim.toml"
    assert f"wrote {written} (used by default" in capsys.readouterr().out
    assert shipped.read_bytes() == before
    fresh = load_robot()
    assert fresh.profile_path("sim") == written and fresh.profile_path("paper").parent == shipped.parent
    assert NominalModel.from_profile(fresh, "sim").name == NominalModel.from_profile(fresh, str(written)).name


def test_identify_out_writes_that_file_and_a_path_chooses_it(capsys, config, tmp_path):
    out = tmp_path / "mine" / "arm.toml"
    assert main(["identify", "--sim", "--seconds", "4", "--no-dither", "--no-rfob", "--out", str(out)]) == 0
    assert f"choose it with --profile {out}" in capsys.readouterr().out
    assert main(["bench", "control", "--ticks", "50", "--profile", str(out)]) == 0


def test_identify_refuses_to_rewrite_a_shipped_profile_before_any_work(capsys, config):
    shipped = config.shipped_profile_path("sim")
    assert main(["identify", "--sim", "--out", str(shipped)]) == 2
    err = capsys.readouterr()
    assert err.err.startswith("error: --out") and "not rewritten" in err.err and err.out == ""


def test_identify_checks_its_flags_first(capsys):
    for argv, word in ((["--seconds", "nan"], "--seconds"), (["--name", "../x"], "--name")):
        assert main(["identify", "--sim", *argv]) == 2
        captured = capsys.readouterr()
        assert captured.err.startswith(f"error: {word}") and captured.out == ""
