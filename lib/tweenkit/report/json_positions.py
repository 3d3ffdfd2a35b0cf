"""Where a JSON pointer's value starts in a JSON text: its offset and its 1-based line.

``check --format github`` and ``--format sarif`` give a ``.gltf`` finding the
line of its pointer (``/animations/0/samplers/2/input`` is the line of that
``"input": 5``). The text is scanned, not parsed with positions thrown away:
each container on a pointer's way is scanned once, member by member, its
members' values skipped with :meth:`json.JSONDecoder.raw_decode` (C speed),
and the offsets of its members remembered, so many pointers into one file
cost about one decoding of it. A repeated key counts as :func:`json.loads`
counts it, the last one wins.

Not checked: that the text is valid JSON beyond the containers on the way;
a pointer that does not resolve, or a text that breaks on the way, gives
``None`` (no position), never an error.
"""
from __future__ import annotations

import json
import re
from bisect import bisect_right
from json.decoder import scanstring

_WS = re.compile(r"[ \t\n\r]*")


def pointer_tokens(pointer: str) -> list[str] | None:
    """The reference tokens of an RFC 6901 pointer (``~1`` is ``/``, ``~0`` is ``~``);
    ``""`` is the whole document (no token). ``None`` when it is no pointer."""
    if pointer == "":
        return []
    if not pointer.startswith("/"):
        return None
    return [t.replace("~1", "/").replace("~0", "~") for t in pointer[1:].split("/")]


class JsonPositions:
    """Offsets and lines of JSON pointers in one JSON ``text``."""

    def __init__(self, text: str):
        self._text = text
        self._decoder = json.JSONDecoder()
        self._newlines = [m.start() for m in re.finditer("\n", text)]
        #: offset of a scanned container -> {member key or index: offset of its value}
        self._members: dict[int, dict] = {}

    def offset(self, pointer: str) -> int | None:
        """The offset of the first character of ``pointer``'s value, or ``None``."""
        tokens = pointer_tokens(pointer)
        if tokens is None:
            return None
        try:
            pos = self._skip_ws(1 if self._text.startswith("\ufeff") else 0)
            for token in tokens:
                pos = self._member(pos, token)
                if pos is None:
                    return None
            return pos
        except (ValueError, IndexError):   # broken JSON on the way
            return None

    def line(self, pointer: str) -> int | None:
        """The 1-based line where ``pointer``'s value starts, or ``None``."""
        pos = self.offset(pointer)
        return None if pos is None else bisect_right(self._newlines, pos) + 1

    # -----------------------------------------------------------------------------------------

    def _skip_ws(self, pos: int) -> int:
        return _WS.match(self._text, pos).end()

    def _member(self, pos: int, token: str) -> int | None:
        members = self._members.get(pos)
        if members is None:
            members = self._members[pos] = self._scan(pos)
        if self._text[pos] == "[":
            return members.get(int(token)) if token.isdigit() else None
        return members.get(token)

    def _scan(self, pos: int) -> dict:
        """The members of the container at ``pos`` (an object's keys, an array's indices)."""
        text, opener = self._text, self._text[pos]
        if opener not in "{[":
            return {}
        closer, members = ("}" if opener == "{" else "]"), {}
        pos = self._skip_ws(pos + 1)
        if text[pos] == closer:
            return members
        while True:
            if opener == "{":
                if text[pos] != '"':
                    raise ValueError(f"expected a key at {pos}")
                key, pos = scanstring(text, pos + 1)
                pos = self._skip_ws(pos)
                if text[pos] != ":":
                    raise ValueError(f"expected ':' at {pos}")
                pos = self._skip_ws(pos + 1)
            else:
                key = len(members)
            members[key] = pos
            _, pos = self._decoder.raw_decode(text, pos)
            pos = self._skip_ws(pos)
            if text[pos] == closer:
                return members
            if text[pos] != ",":
                raise ValueError(f"expected ',' at {pos}")
            pos = self._skip_ws(pos + 1)
