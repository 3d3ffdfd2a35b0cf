"""Reading a TOML file that may come from a hostile repository, within bounds.

``tomllib`` is pure Python: it parses nested arrays and inline tables recursively
(a few hundred ``[`` end in RecursionError), and the parts of a dotted key are
gathered quadratically (a long dotted key takes seconds). So before
parsing, :func:`read_toml` refuses a file larger than :data:`MAX_BYTES`, brackets
nested deeper than :data:`MAX_DEPTH` and a dotted key of more than :data:`MAX_DEPTH`
parts, found by one scan of the text with strings and comments blanked out
(:data:`_STRINGS_AND_COMMENTS`). Real configuration is far inside these bounds.
Every refusal, and every parse error, is an :class:`~tweenkit.errors.InputError`
naming the file and the line (and column, from tomllib's message).
"""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from tweenkit.errors import InputError

#: Largest file read, in bytes. A big pyproject.toml is a few tens of kilobytes; tomllib parses
#: adversarial TOML (short dotted table headers) slowly, so this keeps the worst parse short.
MAX_BYTES = 128 * 1024
#: Deepest nesting of ``[`` / ``{`` (a table header counts too), and most parts of a dotted key.
MAX_DEPTH = 16

#: TOML's four kinds of strings (a multi-line one may end in up to five quotes) and comments. An
#: unterminated string runs to the end of its line (multi-line: of the file), so its text is
#: never taken for keys; tomllib then says what is wrong.
_STRINGS_AND_COMMENTS = re.compile(
    r"'''[\s\S]*?(?:'''(?!')|\Z)|\"\"\"(?:\\[\s\S]|[^\\])*?(?:\"\"\"(?!\")|\Z)"
    r"|\"(?:\\.|[^\"\\\n])*(?:\"|$)|'[^'\n]*(?:'|$)|#[^\n]*", re.MULTILINE)
#: MAX_DEPTH key parts each followed by a dot, starting at a key part's start (bare, or a string
#: blanked to ""); possessive, so a long bare word is scanned once.
_DOTTED = re.compile(r'(?<![A-Za-z0-9_"-])(?:(?:[A-Za-z0-9_-]++|"")[ \t]*+\.[ \t]*+)' + f"{{{MAX_DEPTH}}}")
#: tomllib's "(at line 3, column 7)" / "(at end of document)" suffix.
_AT = re.compile(r"\s*\(at (?:line (\d+), column (\d+)|end of document)\)$")


def read_toml(path: Path, shown: str) -> dict:
    """The TOML document at ``path`` (``shown`` is how messages name the file)."""
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        import tomli as tomllib
    try:
        with open(path, "rb") as f:
            raw = f.read(MAX_BYTES + 1)
    except OSError as exc:
        raise InputError(shown, "", f"cannot read: {exc.strerror or exc}") from None
    if len(raw) > MAX_BYTES:
        raise InputError(shown, "", f"larger than {MAX_BYTES // 1024} KiB; not read as configuration")
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = raw.count(b"\n", 0, exc.start) + 1
        raise InputError(shown, f"line {line}", "not UTF-8 text") from None
    _check_bounds(text, shown)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = str(exc)
        at = _AT.search(message)
        where = ("end of file" if at.group(1) is None else f"line {at.group(1)}, column {at.group(2)}") if at else ""
        raise InputError(shown, where, f"not valid TOML: {_AT.sub('', message)}") from None


def _check_bounds(text: str, shown: str) -> None:
    """InputError at the first line nesting brackets or dotting a key past :data:`MAX_DEPTH`."""
    code = _STRINGS_AND_COMMENTS.sub(lambda m: ('""' if m.group()[0] in "'\"" else "") + "\n" * m.group().count("\n"),
                                     text)
    data = np.frombuffer(code.encode("utf-8"), dtype=np.uint8)
    step = np.isin(data, (ord("["), ord("{"))).astype(np.int32) - np.isin(data, (ord("]"), ord("}")))
    depth = np.cumsum(step)
    deep = np.flatnonzero(depth > MAX_DEPTH)
    if deep.size:
        line = int(np.count_nonzero(data[: deep[0]] == ord("\n"))) + 1
        raise InputError(shown, f"line {line}", f"brackets nested more than {MAX_DEPTH} deep; not read as configuration")
    dotted = _DOTTED.search(code)
    if dotted:
        line = code.count("\n", 0, dotted.start()) + 1
        raise InputError(shown, f"line {line}", f"a dotted key of more than {MAX_DEPTH} parts; not read as configuration")
