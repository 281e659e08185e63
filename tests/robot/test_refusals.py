"""Bad input on the command line: one ``error:`` line naming what is wrong, exit 2, no work done.

Each case is one a new user met: an address that cannot be bound, a port in use, a read-only
command on a missing folder, a degenerate speed-up, a file outside the data folder, output
piped into ``head``, flags of copy/retouch checked only after loading, a too short scripted take;
and a review's list: a push beyond the hand's limits, an edit that would write hundreds of MB, a
border of 1e9 s, a profile that is binary, missing or a FIFO, a count of 0, a FIFO where a file
belongs, a folder made by bad input, an export over the store's own files, flags that differ.
"""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.cli import main
from retouch_console.tools.synthetic import synthetic_recording

ROOT = Path(__file__).resolve().parents[2]


def one_error(capsys, code: int, *words: str) -> str:
    """Assert exit 2 and exactly one ``error:`` line on stderr containing ``words``; return it."""
    captured = capsys.readouterr()
    assert code == 2, captured
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1, captured.err
    assert lines[0].startswith("error: "), lines
    for word in words:
        assert word in lines[0], (word, lines[0])
    return lines[0]


def cli(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run(
        [sys.executable, "-m", "retouch_console.cli", *args],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
        **kwargs,
    )


@pytest.fixture
def data(tmp_path) -> Path:
    store = RecordingStore(tmp_path / "data")
    meta = RecordingMeta(robot="crane_x7", backend="simulation", controller="bilateral")
    store.save(synthetic_recording(200, units=("leader", "follower"), seed=2, meta=meta), "take")
    return store.root


# ---- console: where it listens ---------------------------------------------------------------


def test_an_address_this_machine_cannot_bind_is_an_error(tmp_path, capsys):
    code = main(["console", "--host", "10.255.255.254", "--data-dir", str(tmp_path / "d"), "--no-demo"])
    one_error(capsys, code, "--host 10.255.255.254", "cannot listen")
    assert not (tmp_path / "d").exists()


def test_a_name_that_does_not_resolve_is_an_error(tmp_path, capsys):
    code = main(["console", "--host", "no-such-host.invalid", "--data-dir", str(tmp_path), "--no-demo"])
    one_error(capsys, code, "--host no-such-host.invalid")


def test_a_port_in_use_is_an_error_not_the_next_port(tmp_path, capsys):
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        code = main(["console", "--port", str(port), "--data-dir", str(tmp_path), "--no-demo"])
    one_error(capsys, code, f"--port {port}", "already in use", "--port 0")


@pytest.mark.parametrize("port", ["-1", "65536"])
def test_a_port_out_of_range_is_an_error(tmp_path, capsys, port):
    one_error(capsys, main(["console", "--port", port, "--data-dir", str(tmp_path)]), f"--port {port}")


def test_a_bad_token_is_an_error(tmp_path, capsys):
    one_error(capsys, main(["console", "--token", "short", "--data-dir", str(tmp_path)]), "--token")


@pytest.mark.parametrize("origin", ["lab-pc:8080", "*", "javascript:alert(1)"])
def test_an_allowed_origin_that_is_not_one_is_an_error(tmp_path, capsys, origin):
    code = main(["console", "--port", "0", "--allow-origin", origin, "--data-dir", str(tmp_path)])
    one_error(capsys, code, "--allow-origin")


def test_a_data_folder_that_cannot_be_written_is_an_error_before_the_demo(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code = main(["console", "--port", "0", "--data-dir", str(blocker / "data")])
    one_error(capsys, code, str(blocker / "data"), "not a folder")


def test_port_0_serves_on_a_free_port_and_prints_the_real_url(tmp_path):
    result = cli("console", "--port", "0", "--data-dir", str(tmp_path), "--no-demo", "--seconds", "0.5")
    assert result.returncode == 0, result.stderr
    urls = [line.split()[-1] for line in result.stdout.splitlines() if line.startswith("ReTouch console:")]
    assert len(urls) == 1 and urls[0].startswith("http://127.0.0.1:")
    assert not urls[0].endswith(":0") and "viser" not in result.stdout  # viser's own banner is not shown


# ---- recordings --------------------------------------------------------------------------------


def test_list_of_a_missing_folder_refuses_and_creates_nothing(tmp_path, capsys):
    missing = tmp_path / "no" / "dir"
    one_error(capsys, main(["list", "--data-dir", str(missing)]), str(missing), "no such data folder")
    assert not missing.exists() and not missing.parent.exists()


def test_list_of_the_default_folder_not_made_yet_says_so(tmp_path, capsys, monkeypatch):
    monkeypatch.delenv("RETOUCH_DATA_DIR", raising=False)
    monkeypatch.setenv("XDG_DATA_HOME", str(tmp_path / "xdg"))
    assert main(["list"]) == 0
    assert "0 recordings in" in capsys.readouterr().out
    assert not (tmp_path / "xdg").exists()


@pytest.mark.parametrize("k", ["100000", "1e9"])
def test_a_speed_up_leaving_too_few_samples_is_refused_and_writes_nothing(data, capsys, k):
    before = sorted(p.name for p in data.iterdir())
    line = one_error(capsys, main(["speed-up", "take", k, "--data-dir", str(data)]), "fewer than 10")
    assert "name" not in line
    assert sorted(p.name for p in data.iterdir()) == before


@pytest.mark.parametrize("k", ["0", "-2", "nan", "inf"])
def test_a_speed_up_factor_that_is_not_a_positive_number_is_refused(data, capsys, k):
    one_error(capsys, main(["speed-up", "take", k, "--data-dir", str(data)]), "speed factor")


def test_inspect_takes_the_path_of_a_file_outside_the_data_folder(data, tmp_path, capsys):
    outside = tmp_path / "elsewhere" / "my take.h5"
    outside.parent.mkdir()
    outside.write_bytes((data / "take.h5").read_bytes())
    assert main(["inspect", str(outside), "--data-dir", str(data)]) == 0
    out = capsys.readouterr().out
    assert "200 samples at 500 Hz" in out and str(outside) in out


def test_inspect_of_a_missing_path_says_so(tmp_path, capsys):
    one_error(capsys, main(["inspect", str(tmp_path / "x" / "y.h5")]), "no such file")


def test_inspect_piped_into_head_ends_quietly(data):
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    command = f"{sys.executable} -m retouch_console.cli inspect take --data-dir {data} | head -n 1"
    result = subprocess.run(["bash", "-c", command], capture_output=True, text=True, env=env, timeout=60)
    assert result.stdout.startswith("name") and result.stdout.count("\n") == 1
    assert result.stderr == ""


# ---- headless runs ------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["copy", "take", "--speed", "0"], ["--speed 0", "positive"]),
        (["copy", "take", "--speed", "-2"], ["--speed -2"]),
        (["copy", "take", "--speed", "nan"], ["--speed nan"]),
        (["retouch", "take", "--alpha", "1.5"], ["--alpha 1.5", "between 0 and 1"]),
        (["retouch", "take", "--alpha", "nan"], ["--alpha", "finite"]),
        (["retouch", "take", "--push", "0,3@1-2"], ["--push '0,3@1-2'"]),
        (["retouch", "take", "--push", "0,3,0@2-1"], ["--push", "t0 < t1"]),
        (["retouch", "take", "--push", "0,nan,0@1-2"], ["--push", "finite"]),
        (["copy", "../take"], ["not a valid recording name"]),
        (["record", "--seconds", "0"], ["--seconds 0"]),
        (["record", "--seconds", "nan"], ["--seconds nan"]),
        (["record", "--script", "dance"], ["--script dance", "press"]),
    ],
)
def test_headless_flags_are_checked_before_anything_is_loaded(tmp_path, capsys, argv, words):
    """The data folder does not exist: a check that came after opening the store would say so."""
    missing = tmp_path / "missing"
    code = main([*argv, "--data-dir", str(missing)])
    line = one_error(capsys, code, *words)
    assert "folder" not in line
    assert not missing.exists()


def test_no_progress_bar_is_glued_to_an_error(data):
    result = cli("retouch", "take", "--push", "0,3,0@9-10", "--data-dir", str(data))
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [
        "error: --push window 9-10 s lies beyond 'take' (0.40 s)"
    ], result.stderr


def test_a_take_too_short_for_the_scripted_hand_is_refused(tmp_path, capsys):
    code = main(["record", "--seconds", "1", "--data-dir", str(tmp_path / "d")])
    line = one_error(capsys, code, "--seconds 1", "'press' script needs at least", "rad/s")
    assert "safe stop" not in line
    assert not any(p.suffix == ".h5" for p in (tmp_path / "d").iterdir())


@pytest.mark.slow
@pytest.mark.parametrize("script", ["press", "reach"])
def test_the_shortest_take_allowed_keeps_within_the_velocity_limit(tmp_path, capsys, script):
    """At the minimum duration the refusal names, the take runs without a safe stop."""
    main(["record", "--script", script, "--seconds", "0.01", "--data-dir", str(tmp_path)])
    line = capsys.readouterr().err
    shortest = line.split("needs at least ")[1].split(" s")[0]
    assert main(["record", "--script", script, "--seconds", shortest, "--data-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "safe stop" not in out and "record: saved" in out


# ---- input checked before any work (the review's list) --------------------------------------


def listing(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (
            ["retouch", "take", "--push", "1e9,0,0@1-2"],
            ["--push '1e9,0,0@1-2'", "1e+09 N", "20 N", "max_push"],
        ),
        (["retouch", "take", "--push", "15,15,0@1-2"], ["21.21 N", "max_push"]),
        (["retouch", "take", "--push", "0,3,0@0-5"], ["5 s", "3 s", "max_push_seconds"]),
        (["record", "--seed", "-1"], ["--seed", "-1", "0 .. 4294967295"]),
        (["record", "--seed", "1e3"], ["--seed", "not a whole number"]),
        (["evaluate", "--demos", "0"], ["--demos", "0 is not within 1 .. 100"]),
        (["evaluate", "--trials", "0"], ["--trials", "1 .. 1000"]),
        (["evaluate", "--trials", "1000000000"], ["--trials", "1 .. 1000"]),
        (["evaluate", "--seed", "4294967295"], ["--seed 4294967295", "last trial's seed"]),
        (["hw", "check", "--port", "/dev/null", "--cycles", "0"], ["--cycles", "1 .. 100000"]),
        (["hw", "emulate", "--firmware", "300"], ["--firmware", "0 .. 255"]),
        (["identify", "--sim", "--seconds", "1e9"], ["--seconds 1e+09", "at most 3600"]),
        (["demo", "--seconds", "nan"], ["--seconds nan"]),
        (["train", "x", "--learning-rate", "nan"], ["--learning-rate nan", "must be > 0"]),
        (["train", "x", "--noise", "-1"], ["--noise -1", "within 0 .. 10"]),
        (["train", "x", "--angle-drift", "1e9"], ["--angle-drift 1e+09", "within 0 .. 60 s"]),
        (["evaluate", "--workers", "0"], ["--workers", "1 .. 512"]),
    ],
)
def test_out_of_bounds_values_are_refused_before_any_work(tmp_path, capsys, argv, words):
    missing = tmp_path / "missing"
    stored = argv[0] in ("retouch", "record", "evaluate", "train")  # the others take no data folder
    one_error(capsys, main([*argv, "--data-dir", str(missing)] if stored else argv), *words)
    assert not missing.exists()


@pytest.mark.parametrize("k", ["1e-300", "1e-4", "5e-324"])
def test_a_speed_up_that_would_write_too_much_is_refused_with_its_size(data, capsys, k):
    before = listing(data)
    one_error(
        capsys,
        main(["speed-up", "take", k, "--data-dir", str(data)]),
        "rows",
        "MiB",
        "more than an edit may write",
    )
    assert listing(data) == before


def test_a_copy_slowed_down_beyond_the_edit_limit_is_refused_before_it_runs(data, capsys):
    before = listing(data)
    code = main(["copy", "take", "--speed", "1e-4", "--data-dir", str(data), "--no-progress"])
    one_error(capsys, code, "--speed 0.0001", "rows", "more than an edit may write")
    assert listing(data) == before


def fast_take(data: Path) -> None:
    """A take whose shoulder_tilt peaks at 3 rad/s: ×2 is over its 4.82 rad/s limit."""
    store = RecordingStore(data)
    recording = store.load("take")
    recording.command.velocity[100, 1] = 3.0
    store.save(recording, "fast")


@pytest.mark.parametrize("command", ["copy", "retouch"])
def test_a_run_sped_up_over_the_velocity_limit_is_refused_before_it_starts(data, capsys, command):
    fast_take(data)
    before = listing(data)
    code = main([command, "fast", "--speed", "2", "--data-dir", str(data), "--no-progress"])
    one_error(capsys, code, "--speed 2: 'fast'", "shoulder_tilt", "nothing was run")
    assert listing(data) == before


def test_a_speed_up_over_the_velocity_limit_is_written_with_a_warning(data, capsys):
    fast_take(data)
    assert main(["speed-up", "fast", "2", "--data-dir", str(data)]) == 0
    captured = capsys.readouterr()
    assert "warning: 'fast'" in captured.err and "shoulder_tilt" in captured.err and "wrote" in captured.out


@pytest.mark.parametrize(
    ("border", "words"),
    [
        ("1e9", ["--border 1e9", "wider than 'take'"]),
        ("-1", ["--border -1", ">= 0"]),
    ],
)
def test_a_retime_border_is_bounded_by_the_recording(data, capsys, border, words):
    before = listing(data)
    code = main(["retime", "take", "--profile", "0-0.2:2", "--border", border, "--data-dir", str(data)])
    one_error(capsys, code, *words)
    assert listing(data) == before


def test_retime_takes_no_progress_as_the_other_edits_do(data, capsys):
    code = main(["retime", "take", "--profile", "0-0.2:2", "--no-progress", "--data-dir", str(data)])
    assert code == 0, capsys.readouterr()
    assert "re-timed: saved 'take-rt'" in capsys.readouterr().out


@pytest.fixture
def odd_files(tmp_path) -> dict[str, Path]:
    binary = tmp_path / "binary.toml"
    binary.write_bytes(bytes(range(256)))
    other = tmp_path / "other.toml"
    other.write_text("x = 1\n")
    fifo = tmp_path / "pipe.toml"
    os.mkfifo(fifo)
    return {"binary": binary, "other": other, "fifo": fifo, "missing": tmp_path / "missing.toml"}


@pytest.mark.parametrize(
    ("which", "words"),
    [
        ("binary", ["not UTF-8 text"]),
        ("other", ["missing key"]),
        ("fifo", ["a FIFO", "not a regular file"]),
        ("missing", ["no such file"]),
    ],
)
@pytest.mark.parametrize("command", [["console", "--port", "0", "--no-demo"], ["record"], ["copy", "take"]])
def test_a_profile_is_checked_before_anything_starts(
    tmp_path, capsys, odd_files, never_blocks, which, words, command
):
    missing = tmp_path / "data"
    path = odd_files[which]
    code = main([*command, "--profile", str(path), "--data-dir", str(missing)])
    one_error(capsys, code, f"--profile {path}", *words)
    assert not missing.exists()


def test_a_fifo_is_never_opened_where_a_file_is_expected(data, tmp_path, capsys, never_blocks):
    fifo = tmp_path / "take.csv"
    os.mkfifo(fifo)
    one_error(
        capsys, main(["import-csv", str(fifo), "--data-dir", str(data)]), "a FIFO", "not a regular file"
    )
    h5 = tmp_path / "pipe.h5"
    os.mkfifo(h5)
    one_error(capsys, main(["inspect", str(h5)]), "a FIFO")
    good = tmp_path / "good.csv"
    assert main(["export-csv", "take", str(good), "--data-dir", str(data)]) == 0
    capsys.readouterr()
    good.with_name("good.meta.json").unlink()
    os.mkfifo(good.with_name("good.meta.json"))  # the sidecar the import reads beside the CSV
    one_error(capsys, main(["import-csv", str(good), "--data-dir", str(data)]), "good.meta.json", "a FIFO")
    one_error(capsys, main(["export-csv", "take", str(fifo), "--force", "--data-dir", str(data)]), "a FIFO")
    os.mkfifo(data / "zz.h5")
    one_error(capsys, main(["copy", "zz", "--data-dir", str(data)]), "zz.h5", "a FIFO")
    figure = tmp_path / "figure.png"
    os.mkfifo(figure)
    code = main(["evaluate", "--figure", str(figure), "--data-dir", str(tmp_path / "new")])
    one_error(capsys, code, "--figure", "a FIFO")
    assert not (tmp_path / "new").exists()


@pytest.mark.parametrize(
    "argv",
    [
        ["import-csv", "{tmp}/missing.csv"],
        ["import-csv", "{tmp}/bad.csv"],
        ["retime", "no-such", "--profile", "0-1:2"],
        ["copy", "no-such"],
        ["retouch", "no-such"],
        ["export-aloha", "no-such", "--out", "{tmp}/out"],
        ["recover"],
    ],
)
def test_bad_input_creates_no_folder(tmp_path, capsys, argv):
    (tmp_path / "bad.csv").write_text("time,nonsense\n1,2,3\n")
    new = tmp_path / "NEW"
    code = main([a.replace("{tmp}", str(tmp_path)) for a in argv] + ["--data-dir", str(new)])
    one_error(capsys, code)
    assert not new.exists() and not (tmp_path / "out").exists()


def test_an_export_never_writes_over_the_stores_files(data, tmp_path, capsys):
    original = (data / "take.h5").read_bytes()
    link = tmp_path / "link"
    link.symlink_to(data)
    for target in (
        data / "take.h5",
        link / "take.h5",
        data / ".." / data.name / "take.h5",
        data / ".takes" / "x.csv",
    ):
        code = main(["export-csv", "take", str(target), "--force", "--data-dir", str(data)])
        one_error(capsys, code, "lies in the data folder")
    for out in (data, link, data / ".takes"):
        code = main(["export-aloha", "take", "--out", str(out), "--force", "--data-dir", str(data)])
        one_error(capsys, code, "--out", "lies in the data folder")
    for flag in ("--results", "--figure"):  # evaluate's outputs: refused before any trial
        code = main(["evaluate", flag, str(link / "take.h5"), "--no-progress", "--data-dir", str(data)])
        one_error(capsys, code, flag, "lies in the data folder")
    assert (data / "take.h5").read_bytes() == original
    assert main(["list", "--data-dir", str(data)]) == 0
    assert "1 recordings in" in capsys.readouterr().out


def test_a_bad_flag_is_one_error_line_too(capsys):
    one_error(capsys, main(["record", "--seconds", "x"]), "--seconds", "invalid float", "record --help")
    one_error(capsys, main(["list", "--bogus"]), "unrecognized arguments: --bogus")


def test_the_shared_flags_are_defined_once_and_mean_the_same():
    """Every sub-command's --seed is the one seed type; --data-dir, --no-progress, --profile and
    --force each read the same everywhere (retime's --profile, a speed profile, is the one other
    meaning); the long edits all take --no-progress."""
    from retouch_console.cli import build_parser
    from retouch_console.commands import options

    def commands(parser):
        """(name, sub-parser) of every sub-command, ``hw check`` and ``hw emulate`` included."""
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, sub in action.choices.items():
                    yield name, sub
                    yield from commands(sub)

    seen: dict[str, set] = {}
    takes: dict[str, set[str]] = {}
    for name, sub in commands(build_parser()):
        for action in sub._actions:
            for flag in action.option_strings:
                takes.setdefault(flag, set()).add(name)
                if flag == "--profile" and name == "retime":
                    continue
                seen.setdefault(flag, set()).add(action.type if flag == "--seed" else action.help)
    assert seen["--seed"] == {options.seed}
    for flag in ("--data-dir", "--no-progress", "--profile"):
        assert len(seen[flag]) == 1, (flag, seen[flag])
    assert all("never a file of the data folder" in text for text in seen["--force"])
    assert {"record", "copy", "retouch", "retime", "evaluate"} <= takes["--no-progress"]
