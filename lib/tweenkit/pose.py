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
    m = np.empty((n, 4, 4))
    lin = m[:, :3, :3]
    Q.to_matrix(Q.normalize(rotation, return_mask=True)[0], out=lin)
    if not (scale == 1.0).all():   # unit scale is the common case: skip a strided pass
        lin *= scale[:, None, :]
    m[:, :3, 3] = translation
    m[:, 3, :3] = 0.0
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


def _needed(scene: Scene, wanted) -> set[int]:
    """``wanted`` nodes (default all) and their ancestors."""
    if wanted is None:
        return set(range(len(scene.nodes)))
    need: set[int] = set()
    for w in wanted:
        i = w
        while i is not None and i not in need:
            need.add(i)
            i = scene.nodes[i].parent
    return need


def world_stack(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None
                ) -> tuple[dict[int, int], np.ndarray]:
    """World matrices at ``t`` of ``wanted`` nodes (default all) and their ancestors, stacked:
    ``(row of node, (N, T, 4, 4))``. ``values``: tracks already evaluated at ``t``.

    All local TRS matrices are built in one vectorized pass, then the hierarchy
    is walked one depth level at a time (one batched product per level, not one
    per node).
    """
    need = _needed(scene, wanted)
    order = [i for i in topological(scene) if i in need]
    row = {node: k for k, node in enumerate(order)}
    n, m = len(order), len(t)
    parts = {"translation": np.empty((n, m, 3)), "rotation": np.empty((n, m, 4)), "scale": np.empty((n, m, 3))}
    fixed = []
    for k, i in enumerate(order):
        node = scene.nodes[i]
        if node.matrix is not None and not any((i, p) in tracks for p in parts):
            fixed.append(k)
        for path, out in parts.items():
            key = (i, path)
            if values is not None and key in values:
                out[k] = values[key]
            elif key in tracks:
                out[k] = tracks[key].evaluate(t)
            else:
                out[k] = getattr(node, path)
    local = trs_matrices(parts["translation"].reshape(-1, 3), parts["rotation"].reshape(-1, 4),
                         parts["scale"].reshape(-1, 3)).reshape(n, m, 4, 4)
    for k in fixed:
        local[k] = scene.nodes[order[k]].matrix
    # Depth levels: a parent always precedes its children in ``order``.
    depth = np.zeros(n, dtype=np.int64)
    parent = np.full(n, -1, dtype=np.int64)
    for k, i in enumerate(order):
        p = scene.nodes[i].parent
        if p is not None and p in row and row[p] < k:
            parent[k] = row[p]
            depth[k] = depth[row[p]] + 1
    world = local
    for d in range(1, int(depth.max(initial=0)) + 1):
        ks = np.flatnonzero(depth == d)
        world[ks] = np.matmul(world[parent[ks]], local[ks])
    return row, world


def world_matrices(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None
                   ) -> dict[int, np.ndarray]:
    """World matrices ``(T, 4, 4)`` at ``t`` for ``wanted`` nodes (default all) and, necessarily,
    their ancestors. ``values``: the tracks already evaluated at ``t``, to skip evaluating them
    again. Views of :func:`world_stack`'s stack."""
    row, world = world_stack(scene, tracks, t, wanted, values)
    return {node: world[k] for node, k in row.items()}
