"""The report layer sits below the operations: no module under tweenkit/report imports from
tweenkit.operations, tweenkit.pipelines, tweenkit.io or tweenkit.rules (reports render data;
the pipelines compute it and pass it down). Checked on the source with ``ast``, every import
statement (lazy ones inside functions too), so it stays true."""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPORT = Path(__file__).resolve().parents[3] / "lib" / "tweenkit" / "report"

#: Packages a report module may not import from.
ABOVE = ("tweenkit.operations", "tweenkit.pipelines", "tweenkit.io", "tweenkit.rules")


def _imported(source: str, module: str) -> set[str]:
    """Every module an import statement of ``source`` names (``from a import b`` names ``a`` and
    ``a.b``, b may be a submodule); relative imports resolved against ``module``."""
    out = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parent = module.rsplit(".", node.level)[0]
                base = f"{parent}.{base}" if base else parent
            out |= {base} | {f"{base}.{a.name}" for a in node.names}
    return out


def _forbidden(source: str, module: str) -> list[str]:
    return sorted(m for m in _imported(source, module) if any(m == a or m.startswith(a + ".") for a in ABOVE))


def test_the_checker_sees_every_form_of_import():
    # The test below is only as good as this: each form names a forbidden module.
    for src in ("import tweenkit.io", "from tweenkit.io import load", "from tweenkit import io",
                "from tweenkit.pipelines.figures import x", "def f():\n    from tweenkit.rules import run",
                "from ..operations import repair", "import tweenkit.operations.resample as R"):
        assert _forbidden(src, "tweenkit.report.html"), src
    assert not _forbidden("from tweenkit.report.ranking import worst_first\nfrom . import escape\n"
                          "from tweenkit import iox", "tweenkit.report.html")


@pytest.mark.parametrize("path", sorted(REPORT.glob("*.py")), ids=lambda p: p.name)
def test_report_imports_nothing_above_it(path):
    assert REPORT.is_dir() and len(list(REPORT.glob("*.py"))) >= 5
    assert _forbidden(path.read_text(encoding="utf-8"), f"tweenkit.report.{path.stem}") == []
