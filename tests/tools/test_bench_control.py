"""``retouch-console bench control``: the command runs and ends with its summary line (no timing asserted)."""

import re

from retouch_console.cli import main


def test_bench_control_ends_with_the_tick_line(capsys):
    assert main(["bench", "control", "--ticks", "200", "--profile", "paper"]) == 0
    last = capsys.readouterr().out.strip().splitlines()[-1]
    assert re.fullmatch(r"retouch tick: median \d+\.\d us, p99 \d+\.\d us", last), last
