"""Validators of option values, one per kind, shared by the library's options, the CLI's
flags and ``[tool.tweenkit]``.

Each takes the value and the name of its source (a field in backticks, which the CLI
shows as its flag) and returns the value as the library uses it, or raises
:class:`~tweenkit.errors.BadValue` saying what was expected and what arrived
("`fps` must be a positive number, got 0"). The configuration reader calls the same
functions and re-raises the problem at its file, table and key, so a rule is written
once whatever the source. Numbers are real numbers, not strings and not booleans
(TOML's ``true`` is not 1 fps). What arrived is shown by :func:`shown`: bounded and
with control characters escaped, since it may come from a hostile file.
"""
from __future__ import annotations

import math
import numbers
import re
import reprlib
from dataclasses import fields, replace

from tweenkit.errors import BadValue

#: How much of a bad value a message shows (a hostile file may hold a megabyte string or a
#: table nested many levels deep; reprlib stops at these sizes and depths).
_SHOWN = reprlib.Repr()
_SHOWN.maxstring, _SHOWN.maxother, _SHOWN.maxlong = 60, 60, 40
_SHOWN.maxlist = _SHOWN.maxtuple = _SHOWN.maxdict = _SHOWN.maxset = 4
_SHOWN.maxlevel = 2
_PLAIN_KEY = re.compile(r"[A-Za-z0-9_*?\[\]-]{1,60}")


def shown(value) -> str:
    """``repr(value)`` cut to a few dozen characters (``repr`` escapes control characters);
    booleans as TOML and JSON spell them, since that is where they come from."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return _SHOWN.repr(value)


def shown_key(key) -> str:
    """A table key (or rule code) as it reads in a message: bare when it is a plain name or
    pattern, else quoted like :func:`shown`."""
    key = str(key)
    return key if _PLAIN_KEY.fullmatch(key) else shown(key)


def _real(value) -> float | None:
    """``value`` as a float (an int too large for one is infinite), or None for a non-number."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        return None
    try:
        return float(value)
    except OverflowError:  # TOML integers are unbounded in tomllib
        return math.inf if value > 0 else -math.inf


def positive(value, name: str) -> float:
    """A finite number above 0 (fps, a shell distance)."""
    v = _real(value)
    if v is None or not math.isfinite(v) or v <= 0:
        raise BadValue(name, f"must be a positive number, got {shown(value)}")
    return v


def non_negative(value, name: str, at_most: float | None = None, unit: str = "") -> float:
    """A finite number at least 0 and, when ``at_most`` is given, not above it (in ``unit``)."""
    v = _real(value)
    if v is None or not math.isfinite(v) or v < 0:
        raise BadValue(name, f"must be a non-negative number, got {shown(value)}")
    if at_most is not None and v > at_most:
        raise BadValue(name, f"must be at most {at_most:g}{' ' + unit if unit else ''}, got {shown(value)}")
    return v


def angle_deg(value, name: str) -> float:
    """A limit on the angle between two rotations, degrees: 0 to 180 (no two rotations are
    further apart than 180°, so 180 is "never fails", a fair thing to write)."""
    return non_negative(value, name, at_most=180, unit="degrees")

def count(value, name: str) -> int:
    """A whole number at least 0 (how many plots), as an int; not a bool, not 2.5."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 0:
        raise BadValue(name, f"must be 0 or more, got {shown(value)}")
    return int(value)


def one_of(value, name: str, choices, fold=None, entry: str | None = None) -> str:
    """``value`` when it is one of ``choices`` (strings), after ``fold`` (``str.upper``, ...) if given;
    ``entry`` names the item of a table-valued option it belongs to."""
    if isinstance(value, str) and (fold(value.strip()) if fold else value) in choices:
        return fold(value.strip()) if fold else value
    raise BadValue(name, f"must be one of {', '.join(choices)}, got {shown(value)}", entry=entry)


def boolean(value, name: str) -> bool:
    """``True`` or ``False`` themselves (not 0, 1 or "yes")."""
    if not isinstance(value, bool):
        raise BadValue(name, f"must be true or false, got {shown(value)}")
    return value


def strings(value, name: str, what: str) -> list[str]:
    """A string or a list of strings (``what`` names the items: "rule codes") as a list."""
    items = [value] if isinstance(value, str) else value
    if not isinstance(items, (list, tuple)) or not all(isinstance(v, str) for v in items):
        raise BadValue(name, f"must be a list of {what}, got {shown(value)}")
    return list(items)


def names_or_indices(value, name: str) -> tuple:
    """Animation names or indices as a tuple (one name or index alone is a tuple of one); which
    of them exist is the scene's to say."""
    if isinstance(value, (str, int)) and not isinstance(value, bool):
        value = (value,)
    if not isinstance(value, (list, tuple)):
        raise BadValue(name, f"must be a list of animation names or indices, got {shown(value)}")
    return tuple(value)


def validated(options):
    """``options`` (a dataclass of one job's knobs) with every field passed through its entry of
    the class's ``CHECKS`` table, ``check(value, "`field`")``, as the library uses it; a field
    that holds options of its own (``CheckOptions.resample``) is validated by them. ``None`` is
    "not given" and stays None. The one validation path of every options class: a
    :class:`~tweenkit.errors.BadValue` names the first bad field in backticks."""
    changes = {}
    for f in fields(options):
        value = getattr(options, f.name)
        if value is None:
            continue
        checks = type(options).CHECKS
        changes[f.name] = checks[f.name](value, f"`{f.name}`") if f.name in checks else validated(value)
    return replace(options, **changes)


class Options:
    """Base of the options dataclasses (one per job): ``CHECKS`` maps each field to its check,
    and :meth:`validated` is :func:`validated`."""

    CHECKS: dict = {}

    def validated(self):
        """The options as used, or a BadValue naming the first bad field."""
        return validated(self)
