"""Which reference animation, node and channel each candidate one is measured against.

One rule, used by ``compare``, ``check``, ``resample --report``, the HTML plots and
``reduce``'s verification alike:

* **animations**: by name (the k-th of a name on one side meets the k-th of that name
  on the other); by index only where both are unnamed and both files hold as many
  animations. Left over after that, several animations of one side with disjoint channels
  that together hold exactly the channels of the one animation left on the other side are
  that animation split (a USD stage's Xform samples and its SkelAnimation, which
  ``tweenkit convert`` merges into one glTF animation): each meets its own channels of it.
  An animation that meets nothing is listed (:func:`unmatched_animations`) and its
  channels are unmatched;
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
from dataclasses import replace

from tweenkit.model.pose import channel_map, topological
from tweenkit.io.usd.stage import XFORM_ANIMATION
from tweenkit.model.scene import Animation, Scene


def pairing_name(anim: Animation) -> str:
    """The name an animation pairs by ("" for none): the name it had before ``tweenkit convert``
    when known; a converted clip that had none is unnamed, and so is the USD reader's
    placeholder for a stage's Xform samples (``xformOps``), which no one wrote."""
    if "source_name" in anim.source:
        return anim.source["source_name"]
    if anim.source.get("source_index") is not None or anim.name == XFORM_ANIMATION:
        return ""
    return anim.match_name


def pair_animations(refs: list, cands: list) -> dict[int, int]:
    """Position in ``refs`` -> position in ``cands`` of the animations that meet by the module's
    rule: by name, then by index where both are unnamed and the lists are as long."""
    out: dict[int, int] = {}
    by_name: dict[str, list[int]] = {}
    for j, b in enumerate(cands):
        if pairing_name(b):
            by_name.setdefault(pairing_name(b), []).append(j)
    seen: Counter = Counter()
    for i, a in enumerate(refs):
        name = pairing_name(a)
        if name:
            same = by_name.get(name, ())
            if seen[name] < len(same):
                out[i] = same[seen[name]]
            seen[name] += 1
    if len(refs) == len(cands):
        for i, (a, b) in enumerate(zip(refs, cands)):
            if not pairing_name(a) and not pairing_name(b):
                out[i] = i
    return out


def counterpart(animations, anim: Animation) -> Animation | None:
    """The animation among ``animations`` that ``anim`` meets by name, or, both unnamed, by
    index (the two lists are taken to be as long: ``reduce``'s output and its source)."""
    if pairing_name(anim):
        return next((a for a in animations if pairing_name(a) == pairing_name(anim)), None)
    return next((a for a in animations if a.index == anim.index and not pairing_name(a)), None)


def _part(anim: Animation, channels: list) -> Animation:
    """``anim`` holding only ``channels`` (same name, index and source)."""
    return replace(anim, channels=channels)


def _pairing(ref: Scene, cand: Scene, nodes: dict[int, int] | None = None):
    """``(pairs, met)``: every reference animation with what it meets in the candidate (an
    animation, the part of one it was split from, the merge of several, or None), and the
    ids of the candidate animations met."""
    pairs_at = pair_animations(ref.animations, cand.animations)
    pairs: list = [(a, cand.animations[pairs_at[i]] if i in pairs_at else None)
                   for i, a in enumerate(ref.animations)]
    met = {id(cand.animations[j]) for j in pairs_at.values()}
    left_ref = [a for i, a in enumerate(ref.animations) if i not in pairs_at and a.channels]
    left_cand = [b for b in cand.animations if id(b) not in met and b.channels]
    if (len(left_ref) == 1) == (len(left_cand) == 1) or not left_ref or not left_cand:
        return pairs, met
    nodes = node_map(ref, cand) if nodes is None else nodes
    inv = {c: r for r, c in nodes.items()}
    ref_keys = {id(a): {(ch.node, ch.path) for ch in a.channels} for a in left_ref}
    cand_keys = {id(b): {(inv.get(ch.node, ("cand", ch.node)), ch.path) for ch in b.channels} for b in left_cand}
    many, one, keys_of = ((left_ref, left_cand[0], ref_keys) if len(left_cand) == 1
                          else (left_cand, left_ref[0], cand_keys))
    union = [k for x in many for k in keys_of[id(x)]]
    whole = (cand_keys if one is left_cand[0] else ref_keys)[id(one)]
    if len(union) != len(set(union)) or set(union) != whole:
        return pairs, met
    if one is left_cand[0]:      # reference animations split from one candidate animation
        split = {id(a): _part(one, [ch for ch in one.channels if (inv.get(ch.node), ch.path) in ref_keys[id(a)]])
                 for a in many}
        pairs = [(a, split.get(id(a), b)) for a, b in pairs]
        met.add(id(one))
    else:                        # one reference animation split into several candidate ones
        merged = _part(many[0], [ch for b in many for ch in b.channels])
        pairs = [(a, merged if a is one else b) for a, b in pairs]
        met |= {id(b) for b in many}
    return pairs, met


def match_animations(ref: Scene, cand: Scene, nodes: dict[int, int] | None = None
                     ) -> list[tuple[Animation, Animation | None]]:
    """Every reference animation with what it meets in the candidate (or None); ``nodes``: the
    :func:`node_map`, when known."""
    return _pairing(ref, cand, nodes)[0]


def unmatched_animations(ref: Scene, cand: Scene, nodes: dict[int, int] | None = None) -> list[dict]:
    """Every animation that meets nothing on the other side: ``{"side", "animation", "index",
    "channels", "reason"}``, reference first, in file order."""
    pairs, met = _pairing(ref, cand, nodes)

    def row(side, anim, other):
        how = "name" if pairing_name(anim) else "index (both unnamed, as many animations)"
        return {"side": side, "animation": anim.label, "index": anim.index, "channels": len(anim.channels),
                "reason": f"no animation of that {how} in the {other}"}

    return ([row("reference", a, "candidate") for a, b in pairs if b is None]
            + [row("candidate", b, "reference") for b in cand.animations if id(b) not in met])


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

    pairs, met = _pairing(ref, cand, nodes)
    for a, b in pairs:
        if b is None:
            out += [row("reference", ref, a, ch, "its animation has no counterpart in the candidate")
                    for ch in a.channels]
            continue
        out += [row("reference", ref, a, ch, "its node has no counterpart in the candidate")
                for ch in a.channels if ch.node not in nodes]
        out += [row("candidate", cand, b, ch, "its node has no counterpart in the reference")
                for ch in b.channels if ch.node not in inv]
    for b in cand.animations:
        if id(b) not in met:
            out += [row("candidate", cand, b, ch, "its animation has no counterpart in the reference")
                    for ch in b.channels]
    return out
