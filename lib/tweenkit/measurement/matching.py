"""Which reference animation, node and channel each candidate one is measured against.

One rule, used by ``compare``, ``check``, ``resample --report``, the HTML plots and
``reduce``'s verification alike:

* **animations**: by name (the first of the other side's with that name), else by
  index;
* **nodes**, in three steps, each only among nodes the earlier ones left unpaired:

  1. a **name** that is unique on both sides;
  2. else the node's **path** in the hierarchy (the names from its root down, an
     unnamed node by its place among its parent's children), unique on both sides;
  3. else the **index**, only for nodes without a unique name of their own and only
     when both hierarchies have the same shape (the same nodes under the same
     parents), so an index never pairs nodes that merely share a number after a
     renumbering, nor a renamed node with a stranger.

  A node converted by ``tweenkit convert`` is known by its glTF name and index
  (``customData`` in USD; :attr:`tweenkit.model.scene.Node.match_name`), so a glTF
  meets its own USD conversion node for node.

A channel whose node has no counterpart, on either side, is *unmatched*: it is not
measured against anything, and :func:`unmatched_channels` lists it. A channel whose
node is paired but not animated on the other side is measured against that node's
rest pose there (dropped tracks, e.g. by ``reduce``, are judged that way).
"""
from __future__ import annotations

from collections import Counter

from tweenkit.model.pose import channel_map, topological
from tweenkit.model.scene import Animation, Scene


def counterpart(animations, anim: Animation) -> Animation | None:
    """The animation among ``animations`` that ``anim`` meets: the first with its name, else the one
    with its index, else None."""
    if anim.match_name:
        for a in animations:
            if a.match_name == anim.match_name:
                return a
    for a in animations:
        if a.index == anim.index:
            return a
    return None


def match_animations(ref: Scene, cand: Scene) -> list[tuple[Animation, Animation | None]]:
    """Every reference animation with its candidate counterpart (or None)."""
    return [(a, counterpart(cand.animations, a)) for a in ref.animations]


def _paths(scene: Scene, table: dict) -> list[int | None]:
    """Each node's path of names from its root (an unnamed node as ``#k``, its place among its
    parent's children, or among the roots), as a number: ``table`` maps (parent path's number,
    name) to the path's number, shared by the two scenes so equal numbers are equal paths.
    Numbers, not joined strings: on a 100,000-node chain the strings would hold 5·10⁹ names.
    A node on a cycle (readers refuse them) has none."""
    nodes = scene.nodes
    place: dict[int, int] = {}
    kids: dict[int | None, int] = {}
    for n in nodes:
        place[n.index] = kids.get(n.parent, 0)
        kids[n.parent] = place[n.index] + 1
    out: list[int | None] = [None] * len(nodes)
    for i in topological(scene):   # parents first, wherever they are in the file
        n = nodes[i]
        key = (-1 if n.parent is None else out[n.parent], n.match_name or f"#{place[i]}")
        out[i] = table.setdefault(key, len(table))
    return out


def _converted(scene: Scene) -> bool:
    """Whether ``scene`` is a stage ``tweenkit convert`` wrote: its nodes know their glTF index."""
    return any(n.source_index is not None for n in scene.nodes)


def _shape_keys(scene: Scene) -> dict[int, int]:
    """``node index -> its number for matching``: the glTF index a converted file kept (nodes
    without one, such as wrapper prims, left out), else the node index."""
    if _converted(scene):
        return {n.index: n.source_index for n in scene.nodes if n.source_index is not None}
    return {n.index: n.index for n in scene.nodes}


def _shape(scene: Scene, keys: dict[int, int]) -> dict[int, int | None]:
    """``number -> parent's number`` over the nodes of ``keys`` (a left-out parent is skipped over);
    for a USD stage converted from glTF, the glTF hierarchy it recorded (convert moves skinned
    meshes under their SkelRoot)."""
    recorded = getattr(scene.document, "gltf_parents", None)
    if recorded is not None:
        return {k: recorded.get(k) for k in keys.values()}
    nodes = scene.nodes
    out = {}
    for i, k in keys.items():
        p = nodes[i].parent
        while p is not None and p not in keys:
            p = nodes[p].parent
        out[k] = None if p is None else keys[p]
    return out


def _names(scene: Scene) -> list[str | None]:
    """Each node's name to pair by. In a stage converted from glTF, the prims convert added
    (the wrapper ``/Root``, Skeletons, mesh prims) have none: only converted nodes take part."""
    converted = _converted(scene)
    return [n.match_name if not converted or n.source_index is not None else None for n in scene.nodes]


def _unique(keys: list) -> dict:
    counts = Counter(keys)
    return {k: i for i, k in enumerate(keys) if k is not None and k != "" and counts[k] == 1}


def node_map(ref: Scene, cand: Scene) -> dict[int, int]:
    """Reference node index -> candidate node index, by the module's rule (name, path, then the
    index of same-shaped hierarchies). Nodes left out have no counterpart."""
    out: dict[int, int] = {}
    taken: set[int] = set()

    def pair(ref_keys: list, cand_keys: list) -> None:
        cand_at = _unique([k if i not in taken else None for i, k in enumerate(cand_keys)])
        for k, i in _unique([k if i not in out else None for i, k in enumerate(ref_keys)]).items():
            j = cand_at.get(k)
            if j is not None and j not in taken:
                out[i] = j
                taken.add(j)

    ref_names, cand_names = _names(ref), _names(cand)
    pair(ref_names, cand_names)
    table: dict = {}
    pair(_paths(ref, table), _paths(cand, table))
    ref_keys, cand_keys = _shape_keys(ref), _shape_keys(cand)
    if _shape(ref, ref_keys) == _shape(cand, cand_keys):
        # A node with a name of its own that met nothing by it has no counterpart: a number
        # pairs only nodes that have no unique name to go by.
        named = set(_unique(ref_names).values()), set(_unique(cand_names).values())
        cand_at = {k: j for j, k in cand_keys.items()}
        for i, k in ref_keys.items():
            j = cand_at.get(k)
            if j is not None and i not in out and j not in taken and i not in named[0] and j not in named[1]:
                out[i] = j
                taken.add(j)
    return out


def tracks_in_reference_space(anim: Animation | None, node_map: dict[int, int]) -> dict:
    """The candidate ``anim``'s tracks keyed by the reference node they meet: ``{(node, path): Track}``."""
    inv = {c: r for r, c in node_map.items()}
    return {(inv[k[0]], k[1]): t for k, t in channel_map(anim).items() if k[0] in inv}


def unmatched_channels(ref: Scene, cand: Scene, nodes: dict[int, int] | None = None) -> list[dict]:
    """Every channel with no counterpart, on either side: its animation has none, or its node has
    none. ``{"side": "reference" | "candidate", "animation", "node", "path", "where", "reason"}``,
    reference first, in animation and channel order."""
    nodes = node_map(ref, cand) if nodes is None else nodes
    inv = {c: r for r, c in nodes.items()}
    out = []

    def row(side, scene, anim, ch, reason):
        return {"side": side, "animation": anim.label, "node": scene.node_name(ch.node), "path": ch.path,
                "where": ch.where, "reason": reason}

    met_cand = set()
    for a, b in match_animations(ref, cand):
        if b is None:
            out += [row("reference", ref, a, ch, "no animation of that name or index in the candidate")
                    for ch in a.channels]
            continue
        met_cand.add(id(b))
        out += [row("reference", ref, a, ch, "its node has no counterpart in the candidate")
                for ch in a.channels if ch.node not in nodes]
        out += [row("candidate", cand, b, ch, "its node has no counterpart in the reference")
                for ch in b.channels if ch.node not in inv]
    for b in cand.animations:
        if id(b) not in met_cand:
            out += [row("candidate", cand, b, ch, "no animation of that name or index in the reference")
                    for ch in b.channels]
    return out
