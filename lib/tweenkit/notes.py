"""Notes said once per kind: how many times and the first few places, not a line each.

A file with 45 animation-pointer channels gets one note "carried through
unchanged (…): 45 channels (/animations/0/channels/0, …)", not 45 notes.
Notes stay plain strings everywhere else (summaries, write results); a
:class:`NoteTally` is where a loop over channels, animations or prims
collects them.
"""
from __future__ import annotations

#: Places named in an aggregated note; the count says how many there are in all.
SHOWN_PLACES = 3


class NoteTally:
    """Notes of a loop, grouped by their text (the *kind*), in order of first appearance."""

    def __init__(self):
        self._places: dict[tuple[str, str], list[str]] = {}

    def add(self, kind: str, where: str = "", noun: str = "channel") -> None:
        """One more occurrence of ``kind`` at ``where`` (a JSON pointer, prim path or label);
        ``noun`` names what ``where`` is, for the count."""
        self._places.setdefault((kind, noun), []).append(where)

    def __bool__(self) -> bool:
        return bool(self._places)

    def lines(self) -> list[str]:
        """``where: kind`` for a kind seen once; ``kind: N nouns (a, b, c, …)`` otherwise."""
        out = []
        for (kind, noun), places in self._places.items():
            if len(places) == 1:
                out.append(f"{places[0]}: {kind}" if places[0] else kind)
                continue
            named = [p for p in places if p][:SHOWN_PLACES]
            more = ", …" if len(places) > len(named) else ""
            shown = f" ({', '.join(named)}{more})" if named else ""
            out.append(f"{kind}: {len(places)} {noun}s{shown}")
        return out
