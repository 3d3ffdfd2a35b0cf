"""Hostile inputs as cases: each builds its files in a fresh folder and names the command to run.

Every ``*_cases.py`` module beside this one holds a ``CASES`` list. ``test_hostile_cases.py``
runs each case through the real command in its own process and holds it to the rules every
case shares (the exit code it names, one line on stderr for a refusal, no traceback, no raw
control byte on either stream, nothing left behind); ``tests/bench/hostile_table.py`` runs the
same cases and prints the table of exit code, first stderr line, peak memory and time.
"""
from __future__ import annotations

import importlib
import pkgutil
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Optional


@dataclass(frozen=True)
class Case:
    """One hostile input and the command that meets it.

    ``build(folder)`` writes the case's files under ``folder`` (a fresh, empty folder that is
    also the command's working folder) and returns the ``tweenkit`` arguments. ``exit_code``
    is what the command must exit with. ``check(folder, proc)`` makes further assertions
    (nothing written outside ``folder``, the input unchanged, ...). ``timeout`` is in seconds;
    a case that runs longer fails.
    """
    name: str
    build: Callable[[Path], list]
    exit_code: int
    check: Optional[Callable] = None
    timeout: float = 120.0
    stdin: Optional[bytes] = None
    #: The text a one-line refusal must hold (checked against the first stderr line).
    says: Optional[str] = None


def all_cases() -> list[Case]:
    """Every case of every ``*_cases`` module in this package, in module then list order."""
    out: list[Case] = []
    for info in sorted(pkgutil.iter_modules([str(Path(__file__).parent)]), key=lambda m: m.name):
        if info.name.endswith("_cases") and not info.name.startswith("test_"):  # not the runner itself
            out.extend(importlib.import_module(f"{__package__}.{info.name}").CASES)
    names = [c.name for c in out]
    dupes = {n for n in names if names.count(n) > 1}
    assert not dupes, f"case names must be unique: {sorted(dupes)}"
    return out
