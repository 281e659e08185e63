"""Escaping of data text for the page's markdown, HTML and plain-text sinks (``ui/text.py``).

Structural properties for any string (hypothesis), and CommonMark rendering by markdown-it (a
spec-compliant parser with raw HTML on, as viser's page has it): the escaped text renders as
one paragraph of exactly that text, with no element of its own. The page's own renderer (GFM,
in Chromium) is checked by ``test_browser_markup.py``.
"""

from __future__ import annotations

import html
import re
import unicodedata

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from retouch_console.ui.text import (
    MAX_TEXT,
    as_html_text,
    as_markdown_code,
    as_markdown_text,
    plain_text,
)

#: Characters markdown, GFM or HTML give a meaning somewhere, weighted into the generated text.
SYNTAX = "\\`*_[]()#<>&|!~-+=.:;@/\"'{}$^ \n\t\r\x00\u202e\u2028\ufeff0123456789wW"
texts = st.text(alphabet=st.one_of(st.sampled_from(SYNTAX), st.characters()), max_size=120)

PAYLOADS = [
    '<iframe srcdoc="<script>parent.__pwned=1</script>"></iframe>',
    '<img src=x onerror="window.__pwned=1">',
    "**bold**",
    "[x](javascript:window.__pwned=1)",
    "<script>window.__pwned=1</script>",
    "![i](x)",
    "`code` ~~gone~~ _em_ | a | b |",
    "# heading",
    "1. list",
    "- item",
    "    indented",
    "&lt;img&gt; &amp;",
    "\\*not emphasis\\*",
    "www.example.com https://example.com a@example.com",
    "[^1]",
    "<https://example.com>",
]


def markdown_it():
    markdown_it = pytest.importorskip("markdown_it")
    return markdown_it.MarkdownIt("commonmark", {"html": True}).enable(["table", "strikethrough"])


@given(texts)
def test_unescaping_gives_back_the_plain_text(text):
    escaped = as_markdown_text(text)
    assert html.unescape(escaped) == plain_text(text)
    assert html.unescape(as_html_text(text)) == plain_text(text)


@given(texts)
def test_no_syntax_character_is_left_literal(text):
    escaped = as_markdown_text(text)
    bare = re.sub(r"&#\d+;", "", escaped)  # what is not a character reference
    assert not set(bare) & set("\\`*_[]()#<>&|!~@/+{}$^\"'="), escaped
    assert "\n" not in escaped and "\r" not in escaped
    assert not re.match(r"\s|[-+=]|\d{1,9}[.)]", escaped), escaped  # no block starts at the line's start
    assert not re.search(r"(?i)www\.", escaped)  # no autolink
    assert not set(as_html_text(text)) & set("<>\"'")


@given(texts)
def test_plain_text_is_one_clean_line_of_bounded_length(text):
    line = plain_text(text, limit=40)
    assert len(line) <= 40
    assert not any(unicodedata.category(ch) in ("Cc", "Cf", "Cs", "Zl", "Zp") for ch in line)
    if len(text) <= 40 and all(unicodedata.category(ch)[0] not in "CZ" or ch == " " for ch in text):
        assert line == text  # ordinary text is left as it is


def test_long_text_is_cut_with_an_ellipsis():
    assert plain_text("x" * 1000) == "x" * (MAX_TEXT - 1) + "…"
    assert plain_text("\u200b" * 10_000 + "tail", limit=10) == "…"  # never scans without bound
    assert len(as_markdown_text("<" * 1000)) == len("&#60;") * (MAX_TEXT - 1) + 1


@settings(max_examples=300)
@given(texts)
def test_commonmark_renders_the_escaped_text_as_that_text(text):
    rendered = markdown_it().render(f"**label** {as_markdown_text(text)}END")
    match = re.fullmatch(r"<p><strong>label</strong> (.*)END</p>\n", rendered, re.S)
    assert match, rendered
    assert "<" not in match.group(1), rendered  # no element of its own
    assert html.unescape(match.group(1)) == plain_text(text)


@settings(max_examples=300)
@given(texts)
def test_escaped_text_starting_a_line_starts_no_block(text):
    rendered = markdown_it().render(f"first line  \n{as_markdown_text(text)}END")
    match = re.fullmatch(r"<p>first line<br />\n(.*)END</p>\n", rendered, re.S)
    assert match, rendered
    assert "<" not in match.group(1), rendered
    assert html.unescape(match.group(1)) == plain_text(text)


@settings(max_examples=300)
@given(texts)
def test_a_code_span_shows_the_text_as_it_is(text):
    rendered = markdown_it().render("tags " + as_markdown_code(text))
    match = re.fullmatch(r"<p>tags <code>(.*)</code></p>\n", rendered, re.S)
    assert match, rendered
    assert "<" not in match.group(1), rendered
    assert html.unescape(match.group(1)) == (plain_text(text) or " ")


@pytest.mark.parametrize("payload", PAYLOADS)
def test_payloads_render_literally(payload):
    rendered = markdown_it().render(as_markdown_text(payload))
    assert rendered == f"<p>{html.escape(payload, quote=True)}</p>\n".replace("&#x27;", "'")
    assert html.unescape(as_html_text(payload)) == payload


def elements(rendered: str) -> set[str]:
    """The names of the HTML elements in ``rendered``."""
    return {tag.lower() for tag in re.findall(r"<([A-Za-z][A-Za-z0-9]*)", rendered)}


def test_the_consoles_markdown_makes_no_element_from_a_files_words():
    """The list's rows, the lineage and the status, from metadata full of payloads: only the
    console's own elements (list, bold, code, line breaks, its coloured span) come out."""
    from pathlib import Path
    from types import SimpleNamespace

    from retouch_console.backend.runtime import Mode
    from retouch_console.backend.store.info import RecordingInfo
    from retouch_console.backend.store.recording import RecordingMeta
    from retouch_console.ui.library import lineage_markdown, row_markdown
    from retouch_console.ui.status import head_markdown, loop_markdown

    iframe, img = PAYLOADS[0], PAYLOADS[1]
    meta = RecordingMeta(
        robot="r", backend=img, controller=iframe, parent="evil", operation=iframe, created=iframe,
        outcome=PAYLOADS[3], tags=tuple(PAYLOADS[1:6]), quality=iframe,
    )  # fmt: skip
    infos = [
        RecordingInfo("evil", Path("evil.h5"), 1, RecordingMeta(robot="r", backend="b", controller="c")),
        RecordingInfo("child", Path("child.h5"), 1, meta, rate=500.0, n_samples=500),
        RecordingInfo("broken", Path("broken.h5"), 1, error=f"version {iframe!r} is not a number"),
    ]
    markdown = markdown_it()
    for info in infos[1:]:
        rendered = markdown.render(row_markdown(info))
        assert elements(rendered) <= {"ul", "li", "strong", "code"}, rendered
    rendered = markdown.render(lineage_markdown(infos, "child"))
    assert elements(rendered) <= {"p", "br", "strong"}, rendered
    stats = SimpleNamespace(
        paced=True, rate_hz=500.0, scheduler=img, misses=0,
        period_error_p50_ms=0.0, period_error_p99_ms=0.0, period_error_max_ms=0.0,
    )  # fmt: skip
    state = SimpleNamespace(  # what the status reads of a state
        mode=Mode.PLAY, phase=iframe, mode_time=0.0, running=True, speed=1.0, alpha=0.0,
        recording_time=0.0, recording_duration=1.0, backend=img, stats=stats,
        safety=SimpleNamespace(state="stopping", reason=PAYLOADS[4]),
    )  # fmt: skip
    head = markdown.render(head_markdown(state, (iframe, 0.0, 1.0)))
    assert elements(head) <= {"p", "br", "strong", "span"} and head.count("<span") == 1, head
    assert elements(markdown.render(loop_markdown(state, None, 1))) <= {"p", "br", "strong"}
