"""Node transforms over time: local TRS from tracks (or the rest pose) and world
matrices through the hierarchy.

Matrices are ``(T, 4, 4)`` float64 arrays for column vectors, ``M = T · R · S``
per node and ``W_child = W_parent · M_child``, as glTF defines them. Times are
seconds. A node with an authored ``matrix`` and no animation keeps it.
"""
from __future__ import annotations

import numpy as np

from . import quat as Q
from .scene import Animation, Scene


def trs_matrices(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``T · R · S`` for stacks ``(T, 3)``, ``(T, 4)``, ``(T, 3)``."""
    n = len(rotation)
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = Q.to_matrix(Q.normalize(rotation, return_mask=True)[0]) * scale[:, None, :]
    m[:, :3, 3] = translation
    m[:, 3, 3] = 1.0
    return m


def channel_map(anim: Animation | None) -> dict[tuple[int, str], object]:
    """(node, path) -> Track for an animation (the last channel wins, as players do)."""
    if anim is None:
        return {}
    return {(c.node, c.path): c.track for c in anim.channels}


def local_matrices(scene: Scene, tracks: dict, node: int, t: np.ndarray, values: dict | None = None) -> np.ndarray:
    """Local matrices of ``node`` at times ``t`` under the given (node, path) -> Track map.
    ``values`` may hold the tracks already evaluated at ``t`` (same keys)."""
    n = scene.nodes[node]
    animated = [(node, p) in tracks for p in ("translation", "rotation", "scale")]
    if n.matrix is not None and not any(animated):
        return np.broadcast_to(n.matrix, (len(t), 4, 4)).copy()
    parts = []
    for path, rest in (("translation", n.translation), ("rotation", n.rotation), ("scale", n.scale)):
        track = tracks.get((node, path))
        if values is not None and (node, path) in values:
            parts.append(values[(node, path)])
        else:
            parts.append(track.evaluate(t) if track is not None else np.broadcast_to(rest, (len(t), len(rest))))
    return trs_matrices(*parts)


def topological(scene: Scene) -> list[int]:
    """Node indices with every parent before its children (cycles are cut)."""
    order, seen = [], set()
    roots = [n.index for n in scene.nodes if n.parent is None]
    stack = list(reversed(roots))
    while stack:
        i = stack.pop()
        if i in seen:
            continue
        seen.add(i)
        order.append(i)
        stack.extend(reversed([c for c in scene.nodes[i].children if 0 <= c < len(scene.nodes)]))
    return order


def world_matrices(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None
                   ) -> dict[int, np.ndarray]:
    """World matrices at ``t`` for ``wanted`` nodes (default all) and, necessarily, their ancestors.
    ``values``: the tracks already evaluated at ``t``, to skip evaluating them again."""
    need = set(range(len(scene.nodes))) if wanted is None else set()
    for w in wanted or ():
        i = w
        while i is not None and i not in need:
            need.add(i)
            i = scene.nodes[i].parent
    out: dict[int, np.ndarray] = {}
    for i in topological(scene):
        if i not in need:
            continue
        local = local_matrices(scene, tracks, i, t, values)
        p = scene.nodes[i].parent
        out[i] = local if p is None or p not in out else out[p] @ local
    return out
