"""Defaults from ``[tool.tweenkit]`` in the nearest ``pyproject.toml``.

Keys may use dashes or underscores (``max-angle`` or ``max_angle``). Values
use the CLI's units: degrees, scene units, frames per second.
"""
from __future__ import annotations

from pathlib import Path

from .errors import InputError

KNOWN = {"fps": float, "method": str, "euler_order": str, "max_angle": float, "max_distance": float,
         "shell_distance": float, "strict": bool, "ignore": list, "only": list, "severity": dict}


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
        if not isinstance(value, want):
            raise InputError(path, f"tool.tweenkit.{key}", f"expected {want.__name__}, got {value!r}")
        out[k] = value
    return out
