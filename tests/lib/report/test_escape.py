"""tweenkit.report.escape: each medium's escaping of a name from a file."""
from __future__ import annotations

import csv
import io
import re
import xml.etree.ElementTree as ET

from tweenkit.report import escape as E

#: One name with markup, HTML, a table pipe, a formula, terminal escapes and a workflow command.
HOSTILE = "a[/bold]<script>alert(1)</script>|=cmd\x1b]0;pwned\x07\x1b[2J%0A::warning::x"
RAW = re.compile(r"[\x00-\x08\x0b-\x1f\x7f-\x9f]")


def test_terminal_shows_controls_and_keeps_layout():
    assert E.terminal("t\x1b]0;x\x07\x1b[2J") == "t\\x1b]0;x\\x07\\x1b[2J"
    assert E.terminal("a\tb\nc\x7f\x9b") == "a\tb\nc\\x7f\\x9b"
    assert E.terminal_line("a\tb\nc\r") == "a\\x09b\\x0ac\\x0d"
    assert E.terminal("rtl\u202eevil \ud800") == "rtl\\u202eevil \\ud800"  # bidi override, lone surrogate
    assert E.terminal("plain é ✓ [bold]") == "plain é ✓ [bold]"


def test_html_escapes_markup_and_controls():
    out = E.html(HOSTILE)
    assert isinstance(out, E.Html)
    assert "<" not in out and ">" not in out and not RAW.search(out)
    assert "&lt;script&gt;" in out and "\\x1b" in out
    assert E.html('"\'') == "&quot;&#x27;"
    assert E.html(out) is out  # already HTML: not escaped twice


def test_xml_carries_what_xml_1_0_can():
    el = ET.Element("t", name=E.xml(HOSTILE + "\x00\ufffe"))
    el.text = E.xml(HOSTILE)
    back = ET.fromstring(ET.tostring(el, encoding="unicode"))
    assert back.get("name").startswith("a[/bold]<script>") and "\\x1b" in back.text
    assert E.xml("tab\tnew\nline") == "tab\tnew\nline"


def test_markdown_cell_is_one_inert_cell():
    cell = E.markdown(HOSTILE + "\nnext *em* `code` [l](http://x) \\")
    assert "\n" not in cell and "<" not in cell and not RAW.search(cell)
    unescaped_pipes = re.sub(r"\\.", "", cell).count("|")
    assert unescaped_pipes == 0
    assert "\\*em\\*" in cell and "\\`code\\`" in cell and "\\[l\\]" in cell
    assert E.markdown("a & b") == "a &amp; b"


def test_github_command_cannot_split():
    data = E.command_data(HOSTILE + "\r\nnext")
    assert "\n" not in data and "\r" not in data and not RAW.search(data)
    assert "%250A" in data and data.endswith("%0D%0Anext")
    prop = E.command_property("a:b,c%")
    assert prop == "a%3Ab%2Cc%25"


def test_csv_cell_defuses_formulas_and_keeps_numbers():
    assert E.csv_cell("=HYPERLINK(1)") == "'=HYPERLINK(1)"
    assert [E.csv_cell(v) for v in ("+1", "-x", "@sum", "ok")] == ["'+1", "'-x", "'@sum", "ok"]
    assert E.csv_cell(-0.5) == -0.5 and E.csv_cell(None) is None
    buf = io.StringIO()
    csv.writer(buf).writerow([E.csv_cell("a\nb\x1b")])
    assert buf.getvalue() == "a\\x0ab\\x1b\r\n"
