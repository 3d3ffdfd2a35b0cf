"""Node transforms over time: local TRS from tracks (or the rest pose) and world
matrices through the hierarchy.

Matrices are ``(T, 4, 4)`` float64 arrays for column vectors, ``M = T · R · S``
per node and ``W_child = W_parent · M_child``, as glTF defines them; the hot paths
keep them as affine planes ``(3, 4, ...)``, the top three rows entry by entry
(:func:`trs_planes`, :func:`world_planes`). Times are seconds. A node with an
authored ``matrix`` and no animation keeps it.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tweenkit.maths import quat as Q
from tweenkit.model.scene import Animation, Scene


def trs_matrices(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``T · R · S`` for stacks ``(T, 3)``, ``(T, 4)``, ``(T, 3)``; a zero-length rotation
    counts as the identity (as :func:`tweenkit.maths.quat.normalize` with ``return_mask``)."""
    return trs_planar(np.asarray(translation, dtype=np.float64).T, np.asarray(rotation, dtype=np.float64).T,
                      np.asarray(scale, dtype=np.float64).T)


#: Samples per block in :func:`trs_planes`: its ~25 temporaries then stay in cache.
TRS_BLOCK = 8192


def trs_planar(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``T · R · S`` ``(n, 4, 4)`` from component planes ``(3, n)``, ``(4, n)``, ``(3, n)``:
    :func:`trs_planes` in the matrix layout."""
    return stack_from_planes(trs_planes(translation, rotation, scale))


def stack_from_planes(planes: np.ndarray) -> np.ndarray:
    """Affine planes ``(3, 4, ...)`` (:func:`trs_planes`) as matrices ``(..., 4, 4)``."""
    lead = planes.shape[2:]
    m = np.empty(lead + (4, 4))
    m[..., 3, :3] = 0.0
    m[..., 3, 3] = 1.0
    m[..., :3, :] = np.moveaxis(planes, (0, 1), (-2, -1))
    return m


def trs_planes(translation: np.ndarray, rotation: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """``T · R · S`` as affine planes ``(3, 4, n)`` (``out[i, j]`` is entry ``(i, j)`` of the
    top three rows, column vectors) from component planes ``(3, n)``, ``(4, n)``, ``(3, n)``
    (x, y, z, w rows for the rotation, which need not be unit).

    Planes, not ``(n, 4)`` rows: every product below is one contiguous pass. The
    rotation is ``I + s [...]`` with ``s = 2 / |q|²`` (Rodrigues' formula for a non-unit
    ``q``), so no square root and no normalized copy of ``q`` is needed; a zero-length
    ``q`` gets ``s = 0``, the identity.
    """
    n = rotation.shape[1]
    out = np.empty((3, 4, n))
    unit_scale = bool((scale == 1.0).all())   # the common case: skip the scale pass
    for lo in range(0, n, TRS_BLOCK):
        hi = min(n, lo + TRS_BLOCK)
        x, y, z, w = rotation[:, lo:hi]
        o = out[:, :, lo:hi]
        n2 = x * x
        n2 += y * y
        n2 += z * z
        n2 += w * w
        n2[n2 < Q.ZERO_NORM ** 2] = np.inf   # s = 2 / inf = 0: the identity
        s = np.divide(2.0, n2, out=n2)
        xs, ys, zs = x * s, y * s, z * s
        xx, yy, zz = x * xs, y * ys, z * zs
        xy, xz, yz = x * ys, x * zs, y * zs
        wx, wy, wz = w * xs, w * ys, w * zs
        np.subtract(1.0, yy, out=o[0, 0])
        o[0, 0] -= zz
        np.subtract(xy, wz, out=o[0, 1])
        np.add(xz, wy, out=o[0, 2])
        np.add(xy, wz, out=o[1, 0])
        np.subtract(1.0, xx, out=o[1, 1])
        o[1, 1] -= zz
        np.subtract(yz, wx, out=o[1, 2])
        np.subtract(xz, wy, out=o[2, 0])
        np.add(yz, wx, out=o[2, 1])
        np.subtract(1.0, xx, out=o[2, 2])
        o[2, 2] -= yy
        if not unit_scale:
            o[:, :3] *= scale[None, :, lo:hi]
        o[:, 3] = translation[:, lo:hi]
    return out


def channel_map(anim: Animation | None) -> dict[tuple[int, str], object]:
    """(node, path) -> Track for an animation (the last channel wins, as players do)."""
    if anim is None:
        return {}
    return {(c.node, c.path): c.track for c in anim.channels}


def topological(scene: Scene) -> list[int]:
    """Node indices with every parent before its children, depth first from each root in
    order (cycles are cut). A list for a stack, never the call stack: any depth."""
    nodes = scene.nodes
    n = len(nodes)
    order, seen = [], bytearray(n)
    stack = [x.index for x in reversed(nodes) if x.parent is None]
    pop, push, add = stack.pop, stack.extend, order.append
    while stack:
        i = pop()
        if seen[i]:
            continue
        seen[i] = 1
        add(i)
        kids = nodes[i].children
        if kids:
            push([c for c in reversed(kids) if 0 <= c < n])
    return order


def roots(scene: Scene) -> list[int]:
    """Each node's top ancestor (itself for a root), in one pass down the hierarchy: walking
    up from every node would cost nodes x depth on a long chain. A node on a cycle (which
    readers refuse) is its own root."""
    nodes = scene.nodes
    top = list(range(len(nodes)))
    for i in topological(scene):
        p = nodes[i].parent
        if p is not None:
            top[i] = top[p]
    return top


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


class WorldPlan(NamedTuple):
    """The row layout of a :func:`world_stack`: ``order`` (node per row, by depth, then
    topological), ``row`` (node -> row), ``parent`` (parent row per row, -1 at the top),
    ``levels`` (``(lo, hi, parents)`` per depth 1, 2, ...: the rows ``lo:hi`` and their
    parents' rows, a slice when those are one row or consecutive, else an index array) and
    ``offsets`` (``(rows, planes (3, 4, k, 1))``: the constant product of the nodes folded
    away between each of those rows and its parent row, or None)."""

    order: list
    row: dict
    parent: np.ndarray
    levels: list
    offsets: tuple | None = None


def world_plan(scene: Scene, wanted=None, moving=None) -> WorldPlan:
    """The rows of ``wanted`` nodes (default all) and their ancestors; depends on the
    hierarchy alone, so one plan serves every stack of a comparison.

    ``moving``: the nodes any stack built on the plan animates (both sides of a
    comparison). When given, an ancestor that does not move, is not wanted and is not
    where two wanted chains meet gets no row: it is folded, with its still neighbours,
    into a constant offset of the row below it (:attr:`WorldPlan.offsets`). A
    100,000-node chain with three animated nodes then composes 3 rows per sample, not
    100,000, and the hierarchy's depth costs one matrix product per folded node, once.
    """
    need = _needed(scene, wanted)
    topo = [i for i in topological(scene) if i in need]
    nodes = scene.nodes
    if moving is not None and wanted is not None:
        kept = set(wanted) | (set(moving) & need)
        fan = {}
        for i in topo:   # where two needed chains meet: a row, so no node is folded twice
            p = nodes[i].parent
            if p is not None:
                fan[p] = fan.get(p, 0) + 1
        kept |= {i for i, k in fan.items() if k > 1}
        up_of, folded = {}, {}
        for i in topo:
            if i not in kept:
                continue
            run, p = [], nodes[i].parent
            while p is not None and p not in kept:
                run.append(p)
                p = nodes[p].parent
            up_of[i] = p
            if run:
                folded[i] = run[::-1]          # top first
        topo = [i for i in topo if i in kept]
        parent_of = up_of.__getitem__
    else:
        folded = {}
        parent_of = (lambda i: nodes[i].parent)
    level: dict[int, int] = {}
    for i in topo:   # a parent precedes its children in topological order
        p = parent_of(i)
        level[i] = level[p] + 1 if p is not None and p in level else 0
    order = sorted(topo, key=level.__getitem__)      # stable: topological within a level
    row = {node: k for k, node in enumerate(order)}
    n = len(order)
    depth = np.fromiter((level[i] for i in order), dtype=np.int64, count=n)
    parent = np.fromiter((row[parent_of(i)] if level[i] else -1 for i in order), dtype=np.int64, count=n)
    bounds = np.searchsorted(depth, np.arange(int(depth.max(initial=0)) + 2)).tolist()
    levels = []
    for lo, hi in zip(bounds[1:-1], bounds[2:]):
        up = parent[lo:hi]
        first = int(up[0])
        # Parents that are one row, or consecutive rows in order, are a slice: no gather copy.
        if (up == first).all():
            levels.append((lo, hi, slice(first, first + 1)))
        elif (up == np.arange(first, first + hi - lo)).all():
            levels.append((lo, hi, slice(first, first + hi - lo)))
        else:
            levels.append((lo, hi, up))
    return WorldPlan(order, row, parent, levels, _offsets(scene, folded, row))


def rest_planes(scene: Scene, index: list) -> np.ndarray:
    """The rest local transforms of nodes ``index`` as affine planes ``(3, 4, len(index))``
    (an authored ``matrix`` as it is)."""
    nodes = [scene.nodes[i] for i in index]
    if not nodes:
        return np.empty((3, 4, 0))
    out = trs_planes(np.array([n.translation for n in nodes], dtype=np.float64).T,
                     np.array([n.rotation for n in nodes], dtype=np.float64).T,
                     np.array([n.scale for n in nodes], dtype=np.float64).T)
    for k, n in enumerate(nodes):
        if n.matrix is not None:
            out[:, :, k] = np.asarray(n.matrix, dtype=np.float64)[:3]
    return out


def _offsets(scene: Scene, folded: dict, row: dict) -> tuple | None:
    """``(rows, planes (3, 4, k, 1))``: per row in ``folded`` the product of its folded
    nodes' rest transforms, top first; None when nothing was folded. Every folded node
    belongs to one row, so the cost is one 4x4 product per folded node."""
    if not folded:
        return None
    keys = sorted(folded, key=row.__getitem__)
    flat = [i for k in keys for i in folded[k]]
    local = stack_from_planes(rest_planes(scene, flat))     # (F, 4, 4)
    out = np.empty((3, 4, len(keys), 1))
    pos = 0
    for k, key in enumerate(keys):
        out[:, :, k, 0] = _product(local[pos:pos + len(folded[key])])[:3]
        pos += len(folded[key])
    return np.array([row[k] for k in keys], dtype=np.int64), out


def _product(m: np.ndarray) -> np.ndarray:
    """``m[0] @ m[1] @ ... @ m[-1]`` of a stack ``(F, 4, 4)``, by pairs: log2(F) batched
    products instead of F single ones (a 100,000-node chain: 17 calls)."""
    while len(m) > 1:
        if len(m) % 2:
            m = np.concatenate([m, np.eye(4)[None]])
        m = m[0::2] @ m[1::2]
    return m[0]


def world_planes(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None,
                 plan: WorldPlan | None = None) -> tuple[dict[int, int], np.ndarray]:
    """World transforms at ``t`` of ``wanted`` nodes (default all) and their ancestors, as
    affine planes: ``(row of node, (3, 4, N, T))``, entry ``(i, j)`` of row ``r``'s matrix at
    ``[i, j, r]`` (:func:`trs_planes`). ``values``: tracks already evaluated at ``t``.
    ``plan``: :func:`world_plan` of ``wanted``, when the caller reuses one.

    All local TRS transforms are built in one vectorized pass, then the hierarchy is
    walked one depth level at a time: one batched product per level, on planes. Rows
    are ordered by depth, so each level is one contiguous slice. Planes, not stacked
    4×4 matrices: numpy's ``matmul`` on ``(..., 4, 4)`` costs ~150-400 ns per product
    (a small-matrix loop per sample), while the 36 multiply-adds of an affine product
    run as contiguous passes over a level's samples (:func:`_compose`).
    """
    order, row, parent, levels, offsets = plan or world_plan(scene, wanted)
    n, m = len(order), len(t)
    # Component planes (C, nodes, samples): see trs_planes.
    parts = {"translation": np.empty((3, n, m)), "rotation": np.empty((4, n, m)), "scale": np.empty((3, n, m))}
    fixed = []
    for k, i in enumerate(order):
        node = scene.nodes[i]
        if node.matrix is not None and not any((i, p) in tracks for p in parts):
            fixed.append(k)
        for path, out in parts.items():
            key = (i, path)
            if values is not None and key in values:
                out[:, k] = values[key].T
            elif key in tracks:
                out[:, k] = tracks[key].evaluate(t).T
            else:
                out[:, k] = np.asarray(getattr(node, path), dtype=np.float64)[:, None]
    world = trs_planes(parts["translation"].reshape(3, -1), parts["rotation"].reshape(4, -1),
                       parts["scale"].reshape(3, -1)).reshape(3, 4, n, m)
    del parts
    for k in fixed:
        world[:, :, k] = np.asarray(scene.nodes[order[k]].matrix, dtype=np.float64)[:3, :, None]
    if offsets is not None:
        # M_row <- O_row · M_row: the still nodes folded between a row and its parent row.
        rows, planes = offsets
        out = np.empty((3, 4, len(rows), m))
        _compose(np.broadcast_to(planes, (3, 4, len(rows), m)), world[:, :, rows], out, np.empty((len(rows), m)))
        world[:, :, rows] = out
    if levels:
        widest = max(hi - lo for lo, hi, _ in levels)
        buf = np.empty((3, 4, widest, m))
        scratch = np.empty((widest, m))
        for lo, hi, up in levels:
            # W_child = W_parent · M_child; the parents' rows are all above ``lo``.
            k = hi - lo
            _compose(world[:, :, up], world[:, :, lo:hi], buf[:, :, :k], scratch[:k])
            world[:, :, lo:hi] = buf[:, :, :k]
    return row, world


#: Node-samples per block of :func:`_compose`: a block's planes stay in cache.
COMPOSE_BLOCK = 1 << 13


def _compose(p: np.ndarray, c: np.ndarray, out: np.ndarray, scratch: np.ndarray) -> None:
    """``out = P · C`` for affine planes ``(3, 4, k, T)`` (``p`` may have one row, broadcast):
    ``R = R_p R_c`` and ``t = R_p t_c + t_p``, one contiguous pass per multiply-add, a block
    of samples at a time."""
    step = max(1, COMPOSE_BLOCK // c.shape[2])
    for lo in range(0, c.shape[3], step):
        cols = slice(lo, lo + step)
        pb, cb, ob, sb = p[..., cols], c[..., cols], out[..., cols], scratch[:, :min(step, c.shape[3] - lo)]
        for i in range(3):
            for j in range(4):
                o = ob[i, j]
                np.multiply(pb[i, 0], cb[0, j], out=o)
                np.multiply(pb[i, 1], cb[1, j], out=sb)
                o += sb
                np.multiply(pb[i, 2], cb[2, j], out=sb)
                o += sb
                if j == 3:
                    o += pb[i, 3]


def world_stack(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None,
                plan: WorldPlan | None = None) -> tuple[dict[int, int], np.ndarray]:
    """:func:`world_planes` as stacked matrices: ``(row of node, (N, T, 4, 4))``."""
    row, planes = world_planes(scene, tracks, t, wanted, values, plan)
    return row, stack_from_planes(planes)


def world_matrices(scene: Scene, tracks: dict, t: np.ndarray, wanted=None, values: dict | None = None
                   ) -> dict[int, np.ndarray]:
    """World matrices ``(T, 4, 4)`` at ``t`` for ``wanted`` nodes (default all) and, necessarily,
    their ancestors. ``values``: the tracks already evaluated at ``t``, to skip evaluating them
    again. Views of :func:`world_stack`'s stack."""
    row, world = world_stack(scene, tracks, t, wanted, values)
    return {node: world[k] for node, k in row.items()}
