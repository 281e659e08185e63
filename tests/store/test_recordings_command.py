"""The recordings commands through the one entry point: list, inspect, speed-up, CSV, recover."""

from __future__ import annotations

from retouch_console.backend.store import RecordingMeta, RecordingStore
from retouch_console.backend.store.paths import DATA_DIR_ENV
from retouch_console.cli import main


def test_list_and_inspect(store, rec, capsys):
    store.save(rec, "take")
    assert main(["list", "--data-dir", str(store.root)]) == 0
    out = capsys.readouterr().out
    assert "take" in out and "retouched" in out and "1 recordings in" in out
    assert main(["inspect", "take", "--data-dir", str(store.root)]) == 0
    out = capsys.readouterr().out
    assert "duration    0.400 s, 200 samples at 500 Hz" in out
    assert "origin      retouched from take-x3, speed ×3" in out
    assert "alpha 0.5" in out and "outcome     success" in out


def test_inspect_of_an_invalid_file_exits_2_with_one_error_line(tmp_path, capsys):
    data = tmp_path / "data"
    data.mkdir()
    (data / "broken.h5").write_bytes(b"\x89HDF\r\n\x1a\n" + b"\x00" * 100)
    assert main(["inspect", "broken", "--data-dir", str(data)]) == 2  # the entry point's exit status
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and "broken.h5" in lines[0]
    assert captured.out == ""


def test_the_environment_variable_chooses_the_folder(store, rec, capsys, monkeypatch):
    store.save(rec, "from-env")
    monkeypatch.setenv(DATA_DIR_ENV, str(store.root))
    assert main(["list"]) == 0
    assert "from-env" in capsys.readouterr().out


def test_speed_up_export_import(store, rec, tmp_path, capsys):
    store.save(rec, "take")
    root = ["--data-dir", str(store.root)]
    assert main(["speed-up", "take", "3", *root]) == 0
    assert "wrote 'take-x3'" in capsys.readouterr().out
    csv_path = tmp_path / "take.csv"
    assert main(["export-csv", "take-x3", str(csv_path), *root]) == 0
    assert main(["import-csv", str(csv_path), "--name", "back", "--backend", "hardware", *root]) == 0
    back = RecordingStore(store.root).load("back")
    assert back.meta.operation == "imported" and back.meta.backend == "hardware"
    assert back.n_samples == RecordingStore(store.root).load("take-x3").n_samples
    assert main(["import-csv", str(csv_path), "--name", "back", *root]) == 2  # never overwrites
    assert "already exists" in capsys.readouterr().err


def test_recover_command(store, tmp_path, capsys):
    take = store.begin_take(
        RecordingMeta("test", "simulation", "bilateral"), ("leader", "follower"), ("j",), 100.0
    )
    for i in range(20):
        take.append(i / 100, {"leader": ([1.0],) * 4, "follower": ([2.0],) * 4}, ([3.0],) * 3)
    take.flush()
    # What a killed writer leaves: its journal, unlocked, in another data folder.
    crashed = RecordingStore(tmp_path / "crashed", recover=False)
    crashed.journal_dir.mkdir()
    (crashed.journal_dir / take.path.name).write_bytes(take.path.read_bytes())
    take.abort()
    assert main(["recover", "--data-dir", str(crashed.root)]) == 0
    assert "1 take(s) recovered" in capsys.readouterr().out
    (name,) = crashed.names()
    rec = crashed.load(name)
    assert rec.meta.incomplete and rec.n_samples == 20
    assert list(crashed.journal_dir.iterdir()) == []
