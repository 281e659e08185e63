"""A file's text printed to the terminal: escapes shown, never obeyed (list, inspect, errors)."""

import unicodedata

from hypothesis import given
from hypothesis import strategies as st

from retouch_console.backend.store import RecordingStore
from retouch_console.cli import main
from retouch_console.commands.terminal import SHOWN_ESCAPED, terminal_text
from retouch_console.tools.synthetic import synthetic_recording

HOSTILE = "\x1b[2J\x1b]0;owned\x07x\nfake line\r\u202eman\u200b\x9b"


@given(st.text())
def test_no_control_or_format_character_survives(text):
    shown = terminal_text(text)
    assert "\n" not in shown and "\x1b" not in shown and "\u202e" not in shown
    assert not [char for char in shown if unicodedata.category(char) in SHOWN_ESCAPED]
    shown.encode("utf-8")  # printable to a UTF-8 terminal (a lone surrogate is not)


def test_printable_text_is_left_as_it_is():
    assert terminal_text("take-1 ×2 α 0.5 (copy)") == "take-1 ×2 α 0.5 (copy)"
    assert terminal_text("a\x1bb\nc\u202e") == "a\\x1bb\\x0ac\\u202e"


def test_list_and_inspect_show_a_files_escapes(tmp_path, capsys):
    store = RecordingStore(tmp_path)
    store.save(synthetic_recording(50, seed=1).with_meta(parent=HOSTILE, created=HOSTILE), "take")
    assert main(["list", "--data-dir", str(tmp_path)]) == 0
    assert main(["inspect", "take", "--data-dir", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "\x1b" not in out and "\u202e" not in out and "\r" not in out and "fake line" in out
    assert "\\x1b[2J" in out
    assert not any(line.startswith("fake line") for line in out.splitlines())  # no line of its own


def test_a_log_line_quoting_a_file_stays_one_line():
    import logging

    from retouch_console.commands.terminal import TerminalFormatter

    record = logging.LogRecord("console", logging.WARNING, __file__, 1, "refused: %s", (HOSTILE,), None)
    line = TerminalFormatter("%(levelname)s %(message)s").format(record)
    assert "\n" not in line and "\x1b" not in line and line.startswith("WARNING refused: \\x1b[2J")
