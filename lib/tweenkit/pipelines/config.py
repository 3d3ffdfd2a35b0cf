"""Defaults from ``[tool.tweenkit]`` in the nearest ``pyproject.toml``.

Keys may use dashes or underscores (``max-angle`` or ``max_angle``). Values
use the CLI's units: degrees, scene units, frames per second, absolute
morph-target weights (``max_weight``).

Rule settings (see :mod:`tweenkit.rules.catalogue`)::

    ignore = ["TWEENKIT_DUPLICATE_KEYS", "TWEENKIT_CHANNEL_*"]   # or "A,B"
    only = ["ACCESSOR_ANIMATION_*"]                              # or "A,B"
    severity = { TWEENKIT_ROTATION_HEMISPHERE_FLIP = "error", TWEENKIT_LONG_KEY_GAP = "off" }

Codes may be fnmatch patterns. An unknown code or level is an InputError
naming the file and the key.
"""
from __future__ import annotations

from pathlib import Path

from tweenkit.errors import InputError, UsageError
from tweenkit.rules import check_codes, parse_severity

KNOWN = {"fps": float, "method": str, "euler_order": str, "max_angle": float, "max_distance": float,
         "max_weight": float,          "shell_distance": float, "strict": bool, "ignore": list, "only": list, "severity": dict}
#: Settings that name rules: lists of codes (a comma-separated string is accepted too).
CODE_LISTS = ("ignore", "only")


def find_pyproject(start: Path | None = None) -> Path | None:
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        candidate = folder / "pyproject.toml"
        if candidate.is_file():
            return candidate
    return None


def load_defaults(start: Path | None = None) -> dict:
    """The ``[tool.tweenkit]`` table of the nearest pyproject.toml, keys normalized to underscores."""
    path = find_pyproject(start)
    if path is None:
        return {}
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(path, "", f"cannot read [tool.tweenkit]: {exc}") from None
    table = (data.get("tool") or {}).get("tweenkit") or {}
    out = {}
    for key, value in table.items():
        k = key.replace("-", "_")
        want = KNOWN.get(k)
        if want is None:
            raise InputError(path, f"tool.tweenkit.{key}", f"unknown setting; known: {', '.join(sorted(KNOWN))}")
        if want is float and isinstance(value, (int, float)) and not isinstance(value, bool):
            value = float(value)
        if k in CODE_LISTS or k == "severity":
            out[k] = _rule_setting(path, key, k, value)
            continue
        if not isinstance(value, want):
            raise InputError(path, f"tool.tweenkit.{key}", f"expected {want.__name__}, got {value!r}")
        out[k] = value
    return out


def _rule_setting(path: Path, key: str, k: str, value):
    """``ignore`` / ``only`` as a list of codes, ``severity`` as ``{code: level}``; validated."""

    where = f"tool.tweenkit.{key}"
    try:
        if k in CODE_LISTS:
            if isinstance(value, str):
                value = [value]
            if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
                raise InputError(path, where, f"expected a list of rule codes, got {value!r}")
            return list(check_codes(value, where))
        if isinstance(value, dict):
            bad = [c for c, lv in value.items() if not isinstance(lv, str)]
            if bad:
                raise InputError(path, f"{where}.{bad[0]}", f"expected a level string, got {value[bad[0]]!r}")
            return dict(parse_severity(value, where))
        if isinstance(value, (str, list)) and all(isinstance(v, str) for v in ([value] if isinstance(value, str) else value)):
            return dict(parse_severity(value, where))
        raise InputError(path, where, f"expected a table of CODE = \"error|warning|info|off\", got {value!r}")
    except UsageError as exc:
        message = str(exc).split(": ", 1)[1] if str(exc).startswith(where + ": ") else str(exc)
        raise InputError(path, where, message) from None
