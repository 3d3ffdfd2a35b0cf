"""Where a ``check`` finding is, for the CI formats: the file as the CI sees it, and a line.

* :func:`relative_path`: a checked file relative to the working folder (where
  a CI job runs, so where GitHub's annotations and SARIF's ``%SRCROOT%``
  point), ``None`` when it lies outside;
* :func:`finding_where`: the finding's JSON pointer or USD path (its own, else
  its channel's);
* :func:`pointer_lines`: the line of each pointer in a ``.gltf`` (JSON text,
  :class:`~tweenkit.report.json_positions.JsonPositions`); :func:`finding_lines`
  those of a file result's findings. A ``.glb`` is
  binary and USD paths have no line here (a ``.usda`` prim may be defined in
  another layer), so their findings get none.
"""
from __future__ import annotations

import os
from pathlib import Path

from tweenkit.report.json_positions import JsonPositions

#: Files whose findings can be given a line.
LINE_SUFFIXES = (".gltf",)


def relative_path(file, base) -> str | None:
    """``file`` relative to the folder ``base``, with ``/`` separators; ``None`` outside ``base``."""
    path, root = os.path.abspath(file), os.path.abspath(base)
    try:
        rel = os.path.relpath(path, root)
    except ValueError:            # another drive (Windows)
        return None
    if rel == os.pardir or rel.startswith(os.pardir + os.sep) or os.path.isabs(rel):
        return None
    return Path(rel).as_posix()


def finding_where(finding) -> str:
    """The JSON pointer or USD path a finding names: its own, else its channel's, else ``""``."""
    return finding.pointer or finding.channel or ""


def pointer_lines(file, pointers) -> dict[str, int]:
    """``{pointer: 1-based line}`` for the ``pointers`` found in ``file``, a ``.gltf``;
    empty for other files and for a file that cannot be read as text."""
    if Path(file).suffix.lower() not in LINE_SUFFIXES:
        return {}
    try:
        text = Path(file).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return {}
    positions = JsonPositions(text)
    lines = {p: positions.line(p) for p in set(pointers) if p}
    return {p: n for p, n in lines.items() if n is not None}


def finding_lines(result) -> dict[str, int]:
    """``{pointer: line}`` of the findings of one ``check`` file result (see :func:`pointer_lines`)."""
    if not result.findings:
        return {}
    return pointer_lines(result.file, [finding_where(f) for f in result.findings])
