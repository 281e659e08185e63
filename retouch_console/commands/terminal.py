"""Text from a file, printed to a terminal: control characters shown, never obeyed.

A recording's metadata is anyone's text. Printed raw, an escape sequence in it (``ESC [2J``,
``ESC ]0;…``) clears or retitles the operator's terminal, a newline fakes a line of its own
(``… 0 unreadable``), a right-to-left override turns a name around. So every line a command
prints from a file goes through :func:`terminal_text`: control and invisible format characters
become escapes (``\\x1b``, ``\\x0a``, ``\\u202e``), everything else stays as it is.
"""

from __future__ import annotations

import logging
import unicodedata

#: Unicode categories shown as escapes: controls (C0, DEL, C1), format characters (bidi
#: overrides, zero-width joiners), lone surrogates (a print of one fails) and the line and
#: paragraph separators.
SHOWN_ESCAPED = frozenset({"Cc", "Cf", "Cs", "Zl", "Zp"})


def _escape(char: str) -> str:
    code = ord(char)
    return f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def terminal_text(text: str) -> str:
    """``text`` with every control or format character written as its escape (one line)."""
    if text.isprintable():  # the common case: nothing to do
        return text
    return "".join(
        _escape(char) if unicodedata.category(char) in SHOWN_ESCAPED else char for char in text
    )


class TerminalFormatter(logging.Formatter):
    """A log formatter whose message line shows control characters as escapes: a log line
    that quotes a file's text (a refusal, a notice) stays one line. A traceback after it keeps
    its own lines."""

    def formatMessage(self, record: logging.LogRecord) -> str:  # noqa: N802 (logging's name)
        return terminal_text(super().formatMessage(record))
