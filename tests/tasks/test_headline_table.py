"""The README's headline table, one trial per condition of the real pipeline.

``retouch-console evaluate`` as a user runs it, on an empty data folder: the scripted hand
records the demonstration by bilateral control, it is sped up ×3, the scripted editor operator
edits the ×3 recording once by ReTouch, and each condition's recording is motion-copied with the
command's default first seed. The simulation is seeded, so the outcome is the same on every run
(≈ 25 s on 2 cores: the demonstration ≈ 10 s, the session ≈ 3 s, three trials ≈ 2-3 s each).
"""

from __future__ import annotations

import re

import pytest

from retouch_console.cli import build_parser, main

#: The README's figures (Table I): ×1 succeeds, ×3 fails, ×3 with ReTouch succeeds.
TABLE_LINE = "table: 1x 1/1, 3x 0/1, 3x+retouch 1/1"
#: How the ×3 trials fail in the README's table ("8 wrong position, 2 dropped").
THREE_X_FAILURES = {"wrong position", "dropped"}


def default_seed() -> int:
    """The first trial seed ``evaluate`` uses when given none."""
    return build_parser().parse_args(["evaluate"]).seed


@pytest.mark.slow
def test_one_trial_per_condition_gives_the_readmes_table(tmp_path, capsys):
    figure = tmp_path / "joint4.png"
    data = str(tmp_path / "data")
    status = main(["evaluate", "--trials", "1", "--data-dir", data, "--figure", str(figure), "--no-progress"])
    out = capsys.readouterr().out
    assert status == 0, out[-2000:]
    lines = out.strip().splitlines()
    seed = default_seed()
    assert f"seeds: {seed}" in lines, out[-2000:]
    assert re.search(r"^original: 'tube-transfer-demo' \(.* outcome success\)$", out, re.M), out[:2000]
    assert re.search(r"^ReTouch of 'tube-transfer-demo-x3' .*\(tube in the session: success;", out, re.M)
    trials = {}
    for line in lines:
        m = re.match(r"^(1x|3x|3x\+retouch)\s+seed (\d+)\s+(.+?)\s+tilt ", line)
        if m:
            trials[m[1]] = (int(m[2]), m[3])
    assert trials["1x"] == (seed, "success"), trials
    assert trials["3x"][0] == seed and trials["3x"][1] in THREE_X_FAILURES, trials
    assert trials["3x+retouch"] == (seed, "success"), trials
    assert lines[-1] == TABLE_LINE
    assert figure.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
