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
