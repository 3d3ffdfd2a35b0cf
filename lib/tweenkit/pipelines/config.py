"""Defaults from ``[tool.tweenkit]`` in the nearest ``pyproject.toml``.

Keys may use dashes or underscores (``max-angle`` or ``max_angle``). Values
use the CLI's units: degrees, scene units, frames per second, absolute
morph-target weights (``max_weight``).

Rule settings (see :mod:`tweenkit.rules.catalogue`)::

    ignore = ["TWEENKIT_DUPLICATE_KEYS", "TWEENKIT_CHANNEL_*"]   # or "A,B"
    only = ["ACCESSOR_ANIMATION_*"]                              # or "A,B"
    severity = { TWEENKIT_ROTATION_HEMISPHERE_FLIP = "error", TWEENKIT_LONG_KEY_GAP = "off" }

Codes may be fnmatch patterns. The file is read within bounds
(:mod:`tweenkit.pipelines.toml_file`). Every level is checked: ``tool`` and
``tool.tweenkit`` must be tables, each key must be a setting (an unknown one is
refused with the closest known name, like a typo checker; so is one given both
with a dash and with an underscore), and each value passes the same check as
its flag (:data:`tweenkit.pipelines.check.FIELD_CHECKS`). A bad one is an
:class:`~tweenkit.errors.InputError` naming the file, the table and the key:
``pyproject.toml: [tool.tweenkit] fps: must be a positive number, got nan``.
"""
from __future__ import annotations

import difflib
from pathlib import Path

from tweenkit.errors import BadValue, InputError
from tweenkit.pipelines.check import FIELD_CHECKS
from tweenkit.pipelines.toml_file import read_toml
from tweenkit.values import shown, shown_key

#: The table read, as its header spells it.
TABLE = "tool.tweenkit"


def find_pyproject(start: Path | None = None) -> Path | None:
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        candidate = folder / "pyproject.toml"
        if candidate.is_file():
            return candidate
    return None


def load_defaults(start: Path | None = None) -> dict:
    """The ``[tool.tweenkit]`` settings of the nearest pyproject.toml, keys normalized to
    underscores and values validated (``{}`` when there is no file or no table)."""
    path = find_pyproject(start)
    if path is None:
        return {}
    name = _shown_path(path)
    data = read_toml(path, name)
    tool = _table(data, "tool", "", name)
    return settings(_table(tool, "tweenkit", "tool", name), name)


def settings(table: dict, file: str = "pyproject.toml") -> dict:
    """``[tool.tweenkit]``'s key/values (as parsed) validated: ``{field: value as used}``."""
    out: dict = {}
    spelled: dict = {}
    for key, value in table.items():
        k = key.replace("-", "_")
        place = f"[{TABLE}] {shown_key(key)}"
        check = FIELD_CHECKS.get(k)
        if check is None:
            raise InputError(file, place, _unknown(key))
        if k in spelled:
            raise InputError(file, place, f"given twice (also as {spelled[k]})")
        spelled[k] = shown_key(key)
        try:
            out[k] = check(value, f"`{k}`")
        except BadValue as exc:  # the flag's check; its problem is said at the key instead
            if exc.entry is not None and isinstance(value, dict):  # an entry of a sub-table (severity)
                raise InputError(file, f"[{TABLE}.{shown_key(key)}] {exc.entry}", exc.problem) from None
            raise InputError(file, place, f"{exc.entry} {exc.problem}" if exc.entry else exc.problem) from None
    return out


def _table(parent: dict, key: str, table: str, file: str) -> dict:
    """``parent[key]`` when it is a table (``{}`` when absent); InputError otherwise."""
    value = parent.get(key, {})
    if not isinstance(value, dict):
        raise InputError(file, f"[{table}] {key}" if table else key, f"must be a table, got {shown(value)}")
    return value


def _unknown(key: str) -> str:
    """"unknown setting" with the closest known one, spelled with dashes unless ``key`` uses underscores."""
    def spell(name):
        return name if "_" in key else name.replace("_", "-")

    close = difflib.get_close_matches(key[:64].replace("-", "_"), FIELD_CHECKS, n=1)
    if close:
        return f"unknown setting; did you mean {spell(close[0])}?"
    return f"unknown setting; known: {', '.join(spell(n) for n in sorted(FIELD_CHECKS))}"


def _shown_path(path: Path) -> str:
    """``path`` as messages name it: relative to the working folder when it is there, else absolute."""
    try:
        return str(path.relative_to(Path.cwd().resolve()))
    except (ValueError, OSError):
        return str(path)
