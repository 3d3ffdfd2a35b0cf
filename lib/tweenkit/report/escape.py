"""Names are data, never markup: the one place that escapes text for each medium it goes to.

Every name tweenkit reports comes from a file (node, animation, channel target, USD prim
path, the file's own name) and every such file is hostile. Each renderer passes text
from a file through the function of its medium, here and nowhere else:

============  =====================================================================
medium        what the function does
============  =====================================================================
terminal      :func:`terminal`, :func:`terminal_line`: control characters shown as
              ``\\x1b`` (ESC, BEL, CSI, C1, DEL, lone surrogates, bidi overrides)
rich          markup and emoji codes off for data (``tweenkit_cli.render``'s console);
              the console's strings go through :func:`terminal`
HTML          :func:`html`: ``& < > " '`` as entities, control characters shown;
              :class:`Html` marks text that already is HTML
XML 1.0       :func:`xml`: characters XML 1.0 cannot carry at all (most of C0, even as
              ``&#27;``) shown; the XML writer escapes ``& < > "`` itself
Markdown      :func:`markdown`: one line, ``& < >`` as entities (no raw HTML), every
              other ASCII punctuation backslash-escaped (``|`` cannot split a table
              cell, ``*`` ``_`` ``[`` ``` ` ``` cannot format, no autolinks)
GitHub        :func:`command_data`, :func:`command_property`: workflow-command
              ``%``-escapes (``%`` CR LF; in a property also ``:`` ``,``)
CSV           :func:`csv_cell`: one line per record, and a text cell that starts with
              ``= + - @`` gets a leading ``'`` (a spreadsheet would run it as a formula)
JSON, SARIF   ``json.dumps`` with its default ``ensure_ascii``: every control and
              non-ASCII character is a ``\\u`` escape already; nothing to do here
============  =====================================================================

"Shown" means written as Python writes it in a string literal: ``\\x1b`` for a C0 or C1
control or DEL, ``\\u202e`` for a bidirectional override (it reorders what the reader sees),
``\\ud800`` for a lone surrogate (no UTF-8 writer accepts one). A backslash itself is kept
as it is: this is for people to read, not a round trip.
"""
from __future__ import annotations

import html as _html
import re

#: C0 controls but tab and newline, DEL, C1 controls, bidi embeddings/overrides/isolates,
#: lone surrogates: what a terminal acts on, what reorders text, or what UTF-8 cannot carry.
_UNSHOWN = "\x00-\x08\x0b-\x1f\x7f-\x9f\u202a-\u202e\u2066-\u2069\ud800-\udfff"
_CONTROL = re.compile(f"[{_UNSHOWN}]")
_CONTROL_OR_BREAK = re.compile(f"[{_UNSHOWN}\t\n]")
#: XML 1.0's Char production leaves out the rest of C0 and U+FFFE, U+FFFF (also as references).
_NOT_XML = re.compile(f"[{_UNSHOWN}\ufffe\uffff]")
#: The ASCII punctuation CommonMark lets a backslash escape, but ``& < >`` (entities instead).
_MD_PUNCT = re.compile(r"""([!"#$%'()*+,\-./:;=?@\[\\\]^_`{|}~])""")
#: Text a spreadsheet reads as a formula when a cell starts with it (OWASP: CSV injection).
_FORMULA_START = ("=", "+", "-", "@")


def _shown(match: re.Match) -> str:
    c = ord(match.group(0))
    return f"\\x{c:02x}" if c < 0x100 else f"\\u{c:04x}"


def terminal(text) -> str:
    """``text`` for a terminal: every control character shown (``\\x1b``), tab and newline kept."""
    return _CONTROL.sub(_shown, str(text))


def terminal_line(text) -> str:
    """``text`` for one line of a terminal: every control character shown, tab and newline too."""
    return _CONTROL_OR_BREAK.sub(_shown, str(text))


class Html(str):
    """A string that already is HTML (escaped data, or markup tweenkit wrote): the page's
    writers take it as it is and escape every other string."""

    __slots__ = ()


def html(text) -> Html:
    """``text`` as HTML character data or attribute value (quotes too), control characters
    shown (an HTML page cannot carry most of C0 either). :class:`Html` passes unchanged."""
    if isinstance(text, Html):
        return text
    return Html(_html.escape(terminal(text), quote=True))


def xml(text) -> str:
    """``text`` with every character XML 1.0 cannot carry shown (``\\x1b``); the XML writer
    (``xml.etree``) escapes ``& < > "`` and keeps tab and newline."""
    return _NOT_XML.sub(_shown, str(text))


def markdown(text) -> str:
    """``text`` as Markdown inline text that renders as itself, on one line: no HTML, no
    emphasis, links or code, and a ``|`` that cannot split a table cell (GitHub Flavored
    Markdown)."""
    text = _MD_PUNCT.sub(r"\\\1", terminal_line(text))
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;")


def command_data(text) -> str:
    """A GitHub workflow command's message: control characters shown, then ``%``, CR and LF
    as the runner's ``%25``, ``%0D``, ``%0A`` (so the message cannot start a second command)."""
    return (_CONTROL.sub(lambda m: m.group(0) if m.group(0) == "\r" else _shown(m), str(text))
            .replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A"))


def command_property(text) -> str:
    """A workflow command's property value (``file=``, ``title=``): the message's escapes, and
    ``:`` ``,`` as ``%3A`` ``%2C`` (so it cannot end the properties or start another one)."""
    return command_data(text).replace(":", "%3A").replace(",", "%2C")


def csv_cell(value):
    """A CSV cell: numbers as they are; text on one line (control characters, tab and newline
    shown), with a ``'`` before a leading ``= + - @``, which a spreadsheet would evaluate."""
    if not isinstance(value, str):
        return value
    text = terminal_line(value)
    return "'" + text if text.startswith(_FORMULA_START) else text
