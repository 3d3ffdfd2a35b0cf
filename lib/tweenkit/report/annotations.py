"""``check`` results as CI annotations: one per finding, with a level, a file, a line where known,
a title (the code) and the message. ``check --format github`` writes them as GitHub Actions
workflow commands (``::error file=…,line=…,title=…::…``); the escaping is the renderer's.

Levels are GitHub's: ``error``, ``warning``, and ``notice`` for an info finding. A file
that could not be read at all is one ``error`` titled :data:`UNREADABLE`. The file is
relative to ``base`` (the working folder, where a CI job runs) when it lies inside it;
the line is that of the finding's JSON pointer in a ``.gltf`` (see
:mod:`tweenkit.report.locations`), else ``None``.
"""
from __future__ import annotations

from dataclasses import dataclass

from tweenkit.report.locations import finding_lines, finding_where, relative_path

#: tweenkit severity -> annotation level.
LEVELS = {"error": "error", "warning": "warning", "info": "notice"}
#: The title of an unreadable file's annotation.
UNREADABLE = "unreadable input"


@dataclass(frozen=True)
class Annotation:
    """One annotation: ``level`` (error, warning, notice), ``file``, 1-based ``line`` or None,
    ``title`` and ``message``."""

    level: str
    file: str
    line: int | None
    title: str
    message: str


def annotations(results, base) -> list[Annotation]:
    """The annotations of ``check`` ``results`` (:class:`tweenkit.pipelines.check.FileResult`),
    in result order, findings as listed (errors first)."""
    out = []
    for r in results:
        file = relative_path(r.file, base) or r.file
        lines = finding_lines(r)
        if r.status == "error":
            out.append(Annotation("error", file, None, UNREADABLE, r.error or f"{r.file}: unreadable"))
        out += [Annotation(LEVELS[f.severity], file, lines.get(finding_where(f)), f.code, f.message)
                for f in r.findings]
    return out
