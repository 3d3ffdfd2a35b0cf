"""Which reference animation, node and channel each candidate one is measured against.

One rule, used by ``compare``, ``check``, ``resample --report``, the HTML plots and
``reduce``'s verification alike:

* **animations**: by name (the first of the other side's with that name), else by
  index;
* **nodes**: the same index when the names agree there, else by name.
"""
from __future__ import annotations

from tweenkit.model.pose import channel_map
from tweenkit.model.scene import Animation, Scene


def counterpart(animations, anim: Animation) -> Animation | None:
    """The animation among ``animations`` that ``anim`` meets: the first with its name, else the one
    with its index, else None."""
    if anim.name:
        for a in animations:
            if a.name == anim.name:
                return a
    for a in animations:
        if a.index == anim.index:
            return a
    return None


def match_animations(ref: Scene, cand: Scene) -> list[tuple[Animation, Animation | None]]:
    """Every reference animation with its candidate counterpart (or None)."""
    return [(a, counterpart(cand.animations, a)) for a in ref.animations]


def node_map(ref: Scene, cand: Scene) -> dict[int, int]:
    """Reference node index -> candidate node index (same index when names agree, else by name)."""
    names = {}
    for n in cand.nodes:
        names.setdefault(n.name, n.index)
    out = {}
    for n in ref.nodes:
        if n.index < len(cand.nodes) and cand.nodes[n.index].name == n.name:
            out[n.index] = n.index
        elif n.name in names:
            out[n.index] = names[n.name]
    return out


def tracks_in_reference_space(anim: Animation | None, node_map: dict[int, int]) -> dict:
    """The candidate ``anim``'s tracks keyed by the reference node they meet: ``{(node, path): Track}``."""
    inv = {c: r for r, c in node_map.items()}
    return {(inv[k[0]], k[1]): t for k, t in channel_map(anim).items() if k[0] in inv}
