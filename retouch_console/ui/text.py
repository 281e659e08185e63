"""Text from a recording file or a page, made safe for each place the page shows it.

What viser 1.1's page does with a string depends on where it goes (its client's source, and
Chromium, say so):

- ``gui.add_markdown`` content is parsed as GitHub-flavoured markdown *with raw HTML* (parsed
  by the browser, unsanitised) and rendered by React: an ``<iframe srcdoc>`` in it runs its
  script in the console's origin, which may press any button of the page; ``<img>``,
  ``<script>`` and ``<a>`` elements are made (React drops their string event handlers, does
  not run the script and blanks ``javascript:`` links, but an image still loads its URL);
  ``**x**`` turns bold, ``www.x`` a link. Data parts of markdown go through
  :func:`as_markdown_text` (or :func:`as_markdown_code` for a code span).
- ``gui.add_html`` content is set as ``innerHTML``: every tag is made and every event handler
  (``<img onerror>``) runs. Data parts of HTML go through :func:`as_html_text`.
- Notifications (title, body), widget labels, folder and tab labels, dropdown options, button
  labels, text values, slider marks, plot titles and series labels are rendered as text by React
  or uPlot: no markup. Data shown there goes through :func:`plain_text` only (length, control
  and direction-changing characters), so a file cannot flood or garble the page.

Every function takes any object (``str()`` of it) and never raises.
"""

from __future__ import annotations

import html
import re
import unicodedata

#: Longest piece of data text shown at one place [characters]; longer text ends in "…".
MAX_TEXT = 300
#: Longest message in a notification [characters].
MAX_MESSAGE = 600

#: ASCII punctuation markdown or HTML may read as syntax anywhere on a line: emphasis, code,
#: strike-through, links and images, raw HTML and entities, backslash escapes, tables, headings,
#: footnotes, autolinks (``/`` of ``https://``, ``@`` of an e-mail address). ``-``, ``.``, ``:``,
#: ``,`` and the like stay as they are: on one line, not at its start, they are plain text.
_ALWAYS = frozenset("\\`*_[]()#<>&|!~@/+{}$^\"'=")
#: Unicode categories that become a space: controls (line breaks, tabs, NUL, escapes), lone
#: surrogates (the page's encoder refuses them), line and paragraph separators.
_SPACE = frozenset(("Cc", "Cs", "Zl", "Zp"))
#: Dropped outright: format characters, among them the bidirectional overrides and isolates,
#: which reorder what follows on the page (a name could then read as another), and zero-width ones.
_DROP = "Cf"
#: A line starting with digits and "." or ")" is an ordered list item.
_ORDERED = re.compile(r"\d{1,9}[.)]")
#: "www." starts an autolink in GitHub-flavoured markdown.
_WWW = re.compile(r"(?i)www\.")


def plain_text(value: object, limit: int = MAX_TEXT) -> str:
    """``value`` as one line of at most ``limit`` characters: line breaks, tabs and other control
    characters become spaces, direction overrides and zero-width characters are dropped, and a
    longer text is cut and ends in "…". For sinks that show text as text."""
    if isinstance(value, str):
        text = value
    else:
        try:
            text = str(value)
        except Exception:  # an object that cannot say what it is
            text = f"<{type(value).__name__}>"
    window = 4 * limit + 16  # no more work than the result needs, whatever the text's length
    out: list[str] = []
    for ch in text[:window]:
        category = unicodedata.category(ch)
        if category != _DROP:
            out.append(" " if category in _SPACE else ch)
    line = "".join(out)
    if len(line) > limit or len(text) > window:
        line = line[: max(limit - 1, 0)] + "…"
    return line


def _entity(ch: str) -> str:
    return f"&#{ord(ch)};"


def as_markdown_text(value: object, limit: int = MAX_TEXT) -> str:
    """``value`` (see :func:`plain_text`) as markdown that shows exactly that text: every
    character markdown or HTML could read as syntax is written as a numeric character
    reference (``&#60;`` for ``<``), which both the markdown parser and the HTML one take as a
    literal character, never as syntax. Safe anywhere in a line of markdown, at its start too
    (a leading space, ``-``, ``+``, ``=`` or ``1.`` would start a block), but not inside a code
    span (use :func:`as_markdown_code` there)."""
    line = plain_text(value, limit)
    chars = [_entity(ch) if ch in _ALWAYS else ch for ch in line]
    for match in _WWW.finditer(line):  # the dot of "www." (an autolink otherwise)
        chars[match.end() - 1] = _entity(".")
    if line and (line[0].isspace() or line[0] in "-+="):
        chars[0] = _entity(line[0])
    ordered = _ORDERED.match(line)
    if ordered:
        chars[ordered.end() - 1] = _entity(line[ordered.end() - 1])
    return "".join(chars)


def as_markdown_code(value: object, limit: int = MAX_TEXT) -> str:
    """``value`` (see :func:`plain_text`) as an inline code span that shows exactly that text:
    nothing inside a code span is markdown or HTML, so only its fence must outlast the text's
    own backticks (one more than its longest run), with a space each side when the text begins
    or ends with a backtick or a space (the parser strips one each side)."""
    line = plain_text(value, limit) or " "
    longest = max((len(run) for run in re.findall(r"`+", line)), default=0)
    fence = "`" * (longest + 1)
    # (a text of spaces only keeps them all: the parser strips none there)
    if line.strip(" ") and (line.startswith(("`", " ")) or line.endswith(("`", " "))):
        line = f" {line} "
    return f"{fence}{line}{fence}"


def as_html_text(value: object, limit: int = MAX_TEXT) -> str:
    """``value`` (see :func:`plain_text`) as HTML text or a quoted attribute's value: ``&``,
    ``<``, ``>``, ``"`` and ``'`` escaped."""
    return html.escape(plain_text(value, limit), quote=True)
