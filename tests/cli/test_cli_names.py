"""Names are data, never markup: one hostile name (and file name) walked through every command
and format. Nothing reaches a terminal or an output file as a control character, the XML parses,
the HTML carries no ``<script>``, a GitHub line cannot become a second command, a Markdown table
keeps its columns, and rich never reads a name as markup."""
from __future__ import annotations

import json
import re
import xml.etree.ElementTree as ET

import pytest

from helpers import run_cli
from hostile.names import HOSTILE, HOSTILE_FILE, RAW_CONTROL, hostile_gltf


@pytest.fixture
def files(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ref = hostile_gltf(tmp_path / f"{HOSTILE_FILE}.glb")
    cand = hostile_gltf(tmp_path / "cand.gltf", node=HOSTILE + "2")  # unmatched both ways
    same = hostile_gltf(tmp_path / "same.gltf")
    broken = tmp_path / f"{HOSTILE_FILE}-broken.gltf"
    broken.write_text("{not json")
    return tmp_path, ref, cand, same, broken


def _run(capsys, folder, *args, codes=(0, 1)):
    """Run, hold stdout/stderr to the shared rules, and return stdout and every text output file."""
    before = {p.name for p in folder.iterdir()}
    code, out, err = run_cli(capsys, *args)
    assert code in codes, (args, code, err)
    assert "MarkupError" not in err and "internal error" not in err and "Traceback" not in err, err
    assert not RAW_CONTROL.search(out), (args, out[-400:])
    assert not RAW_CONTROL.search(err), (args, err[-400:])
    written = {}
    for p in folder.iterdir():
        if p.name not in before and p.suffix not in (".glb", ".gltf", ".bin", ".usda", ".usdc"):
            written[p.name] = p.read_text(encoding="utf-8")  # UTF-8: no lone surrogate either
            assert not RAW_CONTROL.search(written[p.name]), (args, p.name)
            p.unlink()
    return out, err, written


def _html_ok(page: str):
    assert page.lstrip().startswith("<!DOCTYPE html>")
    assert "<script" not in page.lower() and "&lt;script&gt;" in page


def _github_ok(text: str):
    for line in text.splitlines():
        m = re.fullmatch(r"::(error|warning|notice) ([^:]*)::(.*)", line)
        assert m, line  # one command per line: properties without "::", nothing after the message's end
        assert "\n" not in m.group(3)


def _markdown_ok(text: str):
    tables: dict[int, int] = {}
    block = 0
    for line in text.splitlines():
        if not line.startswith("|"):
            block += 1
            continue
        cells = re.sub(r"\\.", "", line).count("|")  # an escaped character (\|) is no column
        assert tables.setdefault(block, cells) == cells, line


def test_check_every_format(capsys, files):
    folder, ref, _, _, broken = files
    args = ["check", ref, broken, "--fps", "30", "--max-angle", "0.0001"]
    seen = {}
    for fmt in ("text", "json", "junit", "sarif", "github"):
        out, err, _ = _run(capsys, folder, *args, "--format", fmt, codes=(2,))
        assert err.count("\n") == 1 and "\\x1b" in err  # the broken file's one error line, shown
        seen[fmt] = out
    assert "\\x1b]0;pwned\\x07" in seen["text"] and "[/bold]" in seen["text"]
    ET.fromstring(seen["junit"].split("?>", 1)[1])
    json.loads(seen["json"])
    json.loads(seen["sarif"])
    _github_ok(seen["github"])
    assert seen["github"].count("\n") == 2  # the finding and the unreadable file: no third command
    _, _, written = _run(capsys, folder, *args, "--format", "junit", "-o", "r.xml", "--html", "page.html",
                         codes=(2,))
    ET.fromstring(written["r.xml"].split("?>", 1)[1])
    _html_ok(written["page.html"])


def test_compare_every_format(capsys, files):
    folder, ref, cand, same, _ = files
    for pair in ((ref, cand), (ref, same)):  # unmatched channels; measured channels
        for fmt in ("text", "markdown", "json", "csv"):
            out, _, _ = _run(capsys, folder, "compare", *pair, "--format", fmt)
            if fmt == "markdown":
                _markdown_ok(out)
                assert "<script" not in out
            if fmt == "csv":
                assert "\n=" not in out and ",=" not in out  # no cell starts a formula
            if fmt == "json":
                json.loads(out)
        _, _, written = _run(capsys, folder, "compare", *pair, "--html", "page.html")
        _html_ok(written["page.html"])


def test_gimbal_every_format(capsys, files):
    folder, ref, _, _, broken = files
    for fmt in ("text", "csv", "json"):
        out, err, _ = _run(capsys, folder, "gimbal", ref, broken, "--format", fmt, codes=(2,))
        assert err.count("\n") == 1
        assert HOSTILE[:8] in out
    _, _, written = _run(capsys, folder, "gimbal", ref, "--html", "page.html", "-o", "g.csv", "--format", "csv")
    _html_ok(written["page.html"])
    assert ",=" not in written["g.csv"]


def test_inspect_resample_reduce_convert_rules(capsys, files):
    folder, ref, _, _, _ = files
    for fmt in ("text", "json"):
        out, _, _ = _run(capsys, folder, "inspect", ref, "--format", fmt)
        assert "[/bold]" in out
    _, err, written = _run(capsys, folder, "resample", ref, "-o", "out.glb", "--report", "rep.json", "--reduce")
    assert "\\x1b" in err
    json.loads(written["rep.json"])
    _, err, written = _run(capsys, folder, "reduce", ref, "-o", "red.glb", "--verbose", "--report", "red.json")
    assert "\\x1b" in err
    json.loads(written["red.json"])
    _run(capsys, folder, "convert", ref, "out.usda")
    _run(capsys, folder, "inspect", "out.usda")
    _run(capsys, folder, "rules")


def test_refusals_show_the_name(capsys, files):
    folder, _, _, _, broken = files
    for args in (["inspect", broken], ["inspect", folder / HOSTILE_FILE], ["resample", broken, "-o", "x.glb"]):
        _, err, _ = _run(capsys, folder, *args, codes=(2,))
        assert err.count("\n") == 1 and "\\x1b]0;pwned\\x07" in err, err


def test_console_reads_no_markup_and_shows_controls():
    """The one rich console of the text reports: a string is data, in a print or a table cell."""
    import io

    from rich.table import Table

    from tweenkit_cli.render import text_console

    buf = io.StringIO()
    con = text_console(buf)
    con.print(HOSTILE + " :smile:")
    table = Table()
    table.add_column("node")
    table.add_row(HOSTILE)
    con.print(table)
    out = buf.getvalue()
    assert out.count("a[/bold]<script>") == 2 and ":smile:" in out and out.count("\\x1b]0;pwned\\x07") == 2
    assert not RAW_CONTROL.search(out)
