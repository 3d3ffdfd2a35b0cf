"""Names are data, never markup (issue #25): node, animation and file names that carry rich
markup, HTML, a Markdown pipe, a formula, terminal escapes and a GitHub workflow command.
``tests/cli/test_cli_names.py`` walks the same name through every command and format."""
from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from hostile.cases import Case
from hostile.names import HOSTILE, HOSTILE_FILE, hostile_gltf


def _one(folder):
    hostile_gltf(folder / "h.gltf")
    return folder / "h.gltf"


def _pair(folder):
    hostile_gltf(folder / "h.gltf")
    hostile_gltf(folder / "c.gltf", node=HOSTILE + "2")
    return ["h.gltf", "c.gltf"]


def _broken(folder):
    (folder / f"{HOSTILE_FILE}.gltf").write_text("{not json")
    return ["inspect", f"{HOSTILE_FILE}.gltf"]


def _says_shown(folder, proc):  # (resample --reduce: the 89° peak misses the bound, exit 1)
    assert b"\\x1b]0;pwned\\x07" in proc.stdout + proc.stderr


def _markup_kept(folder, proc):
    assert HOSTILE[:8].encode() in proc.stdout and b"\\x1b[2J" in proc.stdout


def _junit_parses(folder, proc):
    root = ET.parse(folder / "r.xml").getroot()
    assert root.find("testcase").get("name").startswith("a[/bold]<script>")


def _github_one_command_per_line(folder, proc):
    lines = proc.stdout.decode().splitlines()
    assert len(lines) == 1 and re.fullmatch(r"::error [^:]*::.*", lines[0]), lines


def _html_inert(folder, proc):
    page = (folder / "page.html").read_text()
    assert "<script" not in page.lower() and "&lt;script&gt;alert(1)&lt;/script&gt;" in page


def _markdown_columns(folder, proc):
    rows = [re.sub(r"\\.", "", r).count("|") for r in proc.stdout.decode().splitlines() if r.startswith("| ")]
    assert rows == [11, 7, 7, 7], rows  # the channel table's head (10 columns), the unmatched table's (6) and rows


CASES = [
    Case("names-inspect-rich-markup", lambda f: ["inspect", _one(f).name], 0, check=_markup_kept),
    Case("names-check-junit-parses", lambda f: ["check", _one(f).name, "--fps", "30", "--max-angle", "0.0001", "--format",
                                                "junit", "-o", "r.xml"], 1, check=_junit_parses),
    Case("names-check-github-one-command", lambda f: ["check", _one(f).name, "--fps", "30", "--max-angle", "0.0001",
                                                      "--format", "github"], 1,
         check=_github_one_command_per_line),
    Case("names-gimbal-text-escapes", lambda f: ["gimbal", _one(f).name], 1, check=_says_shown),
    Case("names-compare-html-unmatched", lambda f: ["compare", *_pair(f), "--html", "page.html"], 1,
         check=_html_inert),
    Case("names-compare-markdown-columns", lambda f: ["compare", *_pair(f), "--format", "markdown"], 1,
         check=_markdown_columns),
    Case("names-resample-stderr", lambda f: ["resample", _one(f).name, "-o", "o.glb", "--reduce", "--verbose"], 1,
         check=_says_shown),
    Case("names-file-name-refused", _broken, 2, says="\\x1b]0;pwned\\x07"),
]
