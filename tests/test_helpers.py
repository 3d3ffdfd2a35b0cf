"""tests/helpers.require: the one way a test says it needs a tool. Outside CI a missing tool
skips; in CI (CI=true) it fails, so CI always runs everything. pytest.importorskip and
pytest.skip skip in CI too, so no test calls them (a platform without a feature aside)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

import helpers

TESTS = Path(__file__).resolve().parent
#: The skips a test may still take itself: a platform feature, not a tool CI could install.
PLATFORM_SKIPS = ('pytest.skip("not glibc")', 'pytest.skip("no FIFOs on this platform")',
                  'pytest.skip("no /dev/zero")', 'pytest.skip("no writev here")')


def test_require_module_returns_the_module():
    assert helpers.require_module("json").dumps([]) == "[]"


@pytest.mark.parametrize("in_ci,outcome", [(False, pytest.skip.Exception), (True, pytest.fail.Exception)])
def test_a_missing_module_skips_outside_ci_and_fails_in_ci(monkeypatch, in_ci, outcome):
    monkeypatch.setattr(helpers, "IN_CI", in_ci)
    with pytest.raises(outcome, match="no_such_module_tweenkit"):
        helpers.require_module("no_such_module_tweenkit")
    with pytest.raises(outcome, match="a tmpfs"):
        helpers.require(False, "cannot mount a tmpfs")
    helpers.require(True, "never raised")


def test_no_test_skips_past_require():
    bad = []
    for path in sorted(TESTS.rglob("*.py")):
        if path.name == "helpers.py" or "node_modules" in path.parts or path == Path(__file__).resolve():
            continue
        for n, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if re.search(r"\bimportorskip\(|\bpytest\.skip\(", line) and line.strip() not in PLATFORM_SKIPS:
                bad.append(f"{path.relative_to(TESTS)}:{n}: {line.strip()}")
    assert not bad, "call helpers.require / require_module instead: " + "; ".join(bad)
