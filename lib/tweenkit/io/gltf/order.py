"""A glTF document written from a USD stage that ``convert`` made from glTF: its nodes, skins and
meshes back in their glTF order, children and scene roots listed as glTF listed them.

The stage keeps each object's glTF index in customData (see :mod:`tweenkit.io.convert.usd_from_gltf`);
objects without one (added in USD) follow in the order they came.
"""
from __future__ import annotations


def _permutation(origin: list) -> list[int]:
    """New position -> old position: nodes (or skins) that kept their glTF index first, in that
    order, then the others as they came; as they came when the indices repeat."""
    known = [o for o in origin if o is not None]
    if len(set(known)) != len(known):
        return list(range(len(origin)))
    return sorted(range(len(origin)), key=lambda i: (0, origin[i], i) if origin[i] is not None else (1, 0, i))


def restore_hierarchy(gltf: dict, origin: list, children, roots) -> None:
    """List children and scene roots as the glTF the stage came from did (in place):
    ``children`` maps a glTF node index (a string) to its glTF children, ``roots`` the
    default scene's nodes. Nodes they do not name keep their place."""
    if roots is None:
        return
    out = {o: g for g, o in enumerate(origin) if o is not None}
    if len(out) != sum(o is not None for o in origin):
        return  # repeated indices: not a stage tweenkit wrote, or edited
    nodes = gltf.get("nodes") or []
    kept = {int(k): [out[c] for c in v if c in out] for k, v in (children or {}).items() if int(k) in out}
    scene_roots = [out[r] for r in roots if r in out]
    claimed = {c for v in kept.values() for c in v} | set(scene_roots)
    for g, n in enumerate(nodes):
        mine = kept.get(origin[g], []) if origin[g] is not None else []
        now = mine + [c for c in n.get("children", []) if c not in claimed]
        if now:
            n["children"] = now
        else:
            n.pop("children", None)
    sc = gltf["scenes"][0]
    sc_roots = scene_roots + [r for r in sc.get("nodes", []) if r not in claimed]
    if sc_roots:
        sc["nodes"] = sc_roots


def restore_order(gltf: dict, origin: list, skin_origin: list, mesh_origin: list) -> None:
    """Put the nodes, skins and meshes of a stage converted from glTF back in their glTF order
    (in place); ``origin`` / ``skin_origin`` / ``mesh_origin``: each output node's / skin's /
    mesh's glTF index or None."""
    nodes = gltf.get("nodes") or []
    perm = _permutation(origin)
    new_of = {old: new for new, old in enumerate(perm)}
    if perm != list(range(len(perm))):
        gltf["nodes"] = nodes = [nodes[old] for old in perm]
        for n in nodes:
            if "children" in n:
                n["children"] = [new_of[c] for c in n["children"]]
        for sc in gltf.get("scenes", []):
            if "nodes" in sc:
                sc["nodes"] = [new_of[r] for r in sc["nodes"]]
        for skin in gltf.get("skins", []):
            skin["joints"] = [new_of[j] for j in skin["joints"]]
        for a in gltf.get("animations", []):
            for ch in a["channels"]:
                ch["target"]["node"] = new_of[ch["target"]["node"]]
    for kind, key, kept in (("skins", "skin", skin_origin), ("meshes", "mesh", mesh_origin)):
        perm = _permutation(kept)
        if perm != list(range(len(perm))):
            new_of = {old: new for new, old in enumerate(perm)}
            gltf[kind] = [gltf[kind][old] for old in perm]
            for n in nodes:
                if key in n:
                    n[key] = new_of[n[key]]
