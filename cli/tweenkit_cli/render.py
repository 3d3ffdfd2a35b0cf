"""Rendering of library results: text (rich) and JSON. No computation here.

Also the CLI's one way to the terminal: :func:`error` and :func:`messages` (stderr),
:func:`emit` (stdout) and :func:`text_console` (rich, for the text reports). Each shows the
control characters of names from files as ``\\x1b`` (:mod:`tweenkit.report.escape`), and
the console never reads data as rich markup, so no call site has to remember to.
"""
from __future__ import annotations

import contextvars
import csv
import functools
import io
import json
import sys
from pathlib import Path

from tweenkit.report.escape import csv_cell, terminal, terminal_line

from .flags import as_flags

#: ``--quiet`` for this run: only errors reach stderr (:func:`messages` says nothing).
_QUIET: contextvars.ContextVar = contextvars.ContextVar("tweenkit_quiet", default=False)


def set_quiet(value: bool) -> bool:
    """Turn ``--quiet`` on or off for this run (the option's callback; :func:`tweenkit_cli.app.main`
    resets it before each run)."""
    _QUIET.set(bool(value))
    return value


def quiet() -> bool:
    return _QUIET.get()


def one_line(text) -> str:
    """``text`` with every run of white space (newlines included) as one space."""
    return " ".join(str(text).split())


def error(text, prefix: str = "tweenkit") -> None:
    """The one way an error reaches the user: ``tweenkit: error: …`` on one line of stderr
    (:func:`tweenkit_cli.app.main`'s boundary, and each bad file of a batch)."""
    print(f"{prefix}: error: {one_line(terminal(as_flags(text)))}", file=sys.stderr)


def reason(text, prefix: str = "tweenkit") -> None:
    """Why a command exits 1 (or a batch 2): ``tweenkit check: …`` on one line of stderr,
    never silenced by ``--quiet`` (:func:`tweenkit_cli.app.main` prints each
    :class:`tweenkit_cli.exits.Verdict`'s)."""
    print(f"{prefix}: {one_line(terminal(as_flags(text)))}", file=sys.stderr)


def emit(text: str, output: Path | None) -> None:
    """Write a report to ``output`` atomically, or to stdout. Each report's renderer escapes
    names for its own format; on stdout, the terminal's escaping is applied too (a no-op on
    a well-escaped report, and what keeps the terminal safe should one not be)."""
    if output is None:
        text = terminal(text)
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
        sys.stdout.flush()
        return
    from tweenkit.io.files.atomic import write_atomically

    write_atomically([(output, text.encode("utf-8"))])


def records_json(obj, depth: int, indent: int = 2, _level: int = 0) -> str:
    """JSON indented like ``json.dumps(indent=2)`` for the first ``depth`` levels of nesting,
    with everything deeper (each channel, finding, ... record) on one line of its own.

    Same document, one record per line (easy to grep and diff), and the records go
    through json's C encoder: ``indent`` forces the pure-Python one, slow on the
    megabytes a corpus check writes.
    """
    if _level >= depth or not isinstance(obj, (dict, list)) or not obj:
        return json.dumps(obj)
    pad, end = " " * (indent * (_level + 1)), " " * (indent * _level)
    if isinstance(obj, dict):
        # Non-string keys become strings as json.dumps makes them (1 -> "1", True -> "true").
        items = [f"{pad}{json.dumps(k if isinstance(k, str) else json.dumps(k))}: "
                 f"{records_json(v, depth, indent, _level + 1)}" for k, v in obj.items()]
        return "{\n" + ",\n".join(items) + "\n" + end + "}"
    items = [pad + records_json(v, depth, indent, _level + 1) for v in obj]
    return "[\n" + ",\n".join(items) + "\n" + end + "]"


class CsvWriter:
    """``csv.writer`` whose every cell goes through :func:`tweenkit.report.escape.csv_cell`
    (one record per line; a text cell cannot start a spreadsheet formula)."""

    def __init__(self, buf):
        self._w = csv.writer(buf, lineterminator="\n")

    def writerow(self, row) -> None:
        self._w.writerow([csv_cell(v) for v in row])


def text_console(file, **settings):
    """The rich console every text report and progress bar is drawn with: strings are data,
    never markup or emoji codes (style with ``style=``), and their control characters are
    shown (:func:`tweenkit.report.escape.terminal`). ``settings`` override the defaults:
    no highlighting, soft wrap, 120 columns unless ``file`` is a terminal."""
    settings = {"highlight": False, "soft_wrap": True, "width": 120 if not file.isatty() else None, **settings}
    # NO_COLOR is respected (rich does) and a file or pipe is never coloured.
    return _data_console()(file=file, markup=False, emoji=False, **settings)


@functools.cache
def _data_console():
    """rich's Console, with every string it renders (printed, or a table cell) first through
    :func:`tweenkit.report.escape.terminal`: the one place rich meets names from files."""
    from rich.console import Console

    class DataConsole(Console):
        def render_str(self, text, **kwargs):
            return super().render_str(terminal(text), **kwargs)

    return DataConsole


def messages(lines) -> None:
    """Lines on stderr (summaries, notes, warnings), with the library's option names as flags;
    nothing with ``--quiet``. Errors go through :func:`error`, which ``--quiet`` never silences."""
    if _QUIET.get():
        return
    for line in lines:  # each one line: a name's newline or control character is shown
        print(terminal_line(as_flags(line)), file=sys.stderr)


def resample_summary(src: Path, dst: Path, summary, written) -> None:
    lines = [f"{src} -> {dst}: {len(summary.animations)} animation(s), {len(summary.channels)} channel(s) at "
             f"{summary.fps:g} fps (--method {summary.method}), {summary.keys_in} keys in, "
             f"{summary.keys_out} keys out"]
    lines += [f"note: {n}" for n in list(summary.notes) + list(written.notes)]
    messages(lines)


def inspect_json(info: dict) -> str:
    return json.dumps(info, indent=2)


def inspect_text(info: dict) -> str:
    from rich.table import Table

    buf = io.StringIO()
    console = text_console(buf)
    console.print(f"{info['file']} ({info['format']}): {len(info['nodes'])} nodes, "
                  f"{len(info['animations'])} animation(s)")
    for a in info["animations"]:
        fps = "-" if a["estimated_fps"] is None else f"{a['estimated_fps']:g}"
        paths = ", ".join(f"{k} {v}" for k, v in a["channels_by_path"].items()) or "none"
        console.print()
        console.print(a["animation"], style="bold", end="")
        console.print(f" (#{a['index']}): {a['start']:g}–{a['end']:g} s, "
                      f"duration {a['duration']:g} s, ~{fps} fps{'' if a['uniform_keys'] else ' (non-uniform keys)'}, "
                      f"{a['keys']} keys; channels: {paths}")
        table = Table(show_edge=False, pad_edge=False)
        # USD prims of one name recur under different parents (prim_0 under each of nine
        # groups): the prim path (and attribute) is what tells their channels apart.
        where = ("where",) if info["format"] == "usd" else ()
        for col in ("node", "path", "interpolation", "keys", "start", "end", *where):
            table.add_column(col, justify="right" if col in ("keys", "start", "end") else "left",
                             overflow="fold" if col == "where" else "ellipsis",   # a path is not cut short
                             min_width=max((len(c["where"]) for c in a["channels"]), default=0)
                             if col == "where" else None)
        for c in a["channels"]:
            path = c["path"] + (" (pointer)" if c["pointer"] else "")
            table.add_row(c["node"], path, c["interpolation"], str(c["keys"]), f"{c['start']:g}", f"{c['end']:g}",
                          *(c["where"] for _ in where))
        console.print(table)
        for p in a["passthrough"]:
            console.print(f"  carried through unchanged: {p['where']} ({p['target']}): {p['reason']}")
    return buf.getvalue()
