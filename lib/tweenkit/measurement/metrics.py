"""What a resample cost: angular, world-space (shell distance) and skinned-vertex error.

Every figure compares the *reference* curve, as its format defines it, with
the *candidate*, as a player evaluates it (glTF Appendix C for both). Both are
sampled on the dense set of :mod:`tweenkit.model.sampling`: every key of either
side, the midpoints between neighbouring keys, and a 240 Hz grid over the
animation's whole range. Means and RMS are over those samples (the grid
dominates, so they approximate time averages).

* **Angle** (degrees): the rotation angle of ``q_ref⁻¹ q_cand`` per channel.
* **Shell distance** (scene units), in ACL's sense: three virtual vertices at
  distance ``d`` on the node's local X, Y and Z axes are carried through the
  full hierarchy (translation, rotation, scale of every ancestor) under the
  reference and under the candidate; the error is the largest distance between
  the two positions of a vertex. ``d`` defaults to the radius of what the node
  moves: its own mesh, the skinned vertices it influences (measured in the
  joint's bind space), or its descendants' meshes (bounded through their rest
  transforms); 1 unit when it moves nothing. ``shell_distance`` overrides it.
* **Skinned vertices** (scene units): the largest displacement of any skinned
  vertex, ``Σ w_k · W_joint_k · IBM_k · v``, between reference and candidate,
  at every key and midpoint (the 240 Hz grid is skipped there: cost is per
  vertex), streamed a chunk of times at a time (:data:`SKIN_SAMPLES`). Morph
  targets are not included.
* **Weights** (absolute weight units): per sample the largest ``|Δw|`` over a
  weights channel's morph targets; max, mean and RMS, with the worst target
  and time (:mod:`tweenkit.measurement.weights`).

The metric that turns two world transforms into a distance is a named,
swappable object (:class:`ShellMetric`), as in ACL.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from functools import partial
from types import SimpleNamespace

import numpy as np

from tweenkit.budget import Holdings, animation_keys, animation_where, check, curves
from tweenkit.io.compression.draco import fallback_note, recount_note
from tweenkit.maths import quat as Q
from tweenkit.measurement.matching import (
    match_animations,
    node_map,
    tracks_in_reference_space,
    unmatched_animations,
    unmatched_channels,
)
from tweenkit.measurement.weights import WeightError, weight_errors
from tweenkit.model.arcs import angle_averages, is_arc, is_linear, largest_angles, largest_differences
from tweenkit.model.curves import Track
from tweenkit.model.kernels import evaluate_tracks
from tweenkit.model.pose import (
    channel_map,
    rest_planes,
    roots,
    stack_from_planes,
    topological,
    world_matrices,
    world_plan,
    world_planes,
    world_stack,
)
from tweenkit.model.sampling import DENSE_RATE, dense_chunks, dense_size
from tweenkit.model.scene import Animation, Scene
from tweenkit.parallel.threads import in_threads, ordered_map

#: Time samples evaluated at once; bounds memory for long, large scenes.
CHUNK = 8192
#: Node-samples per chunk for the world transforms (~48 MB per (3, 4, N, T) float64 planes).
SAMPLE_BUDGET = 1 << 19
#: Above this many node-samples an animation is measured per root subtree (:func:`splits_by_subtree`).
SPLIT_BUDGET = 1 << 24
#: What one depth level of the world planes costs per chunk, in samples (:func:`_check_budget`):
#: its ~40 numpy calls take as long as ~4,000 samples of a wide level.
LEVEL_SAMPLES = 4096
#: Node-samples per block of :meth:`ShellMetric.planes`.
PLANE_BLOCK = 1 << 13
#: Vertex-samples (skinned vertices x times) per chunk of the skinned-vertex metric: its
#: displacements (24 B each) and errors take ~40 MB a chunk.
SKIN_SAMPLES = 1 << 20
#: Fallback shell distance (scene units) for a node that moves no geometry.
FALLBACK_SHELL = 1.0


class ShellMetric:
    """Distance between virtual vertices at ``d`` on the local axes, after two world transforms.

    A metric maps world matrices ``(T, 4, 4)`` of one node and its distance ``d``
    to a per-sample error ``(T,)``. One with ``stacked = True`` (this one) also
    takes stacks ``(N, T, 4, 4)`` with ``d`` of shape ``(N,)`` and returns
    ``(N, T)``; :func:`measure` then calls it once for all nodes. A subclass
    that overrides ``__call__`` for single nodes only sets ``stacked = False``.
    """

    name = "shell"
    stacked = True

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        # A subclass that redefines the distance on matrices only is called with matrices:
        # the planar form below would measure something else.
        if "__call__" in vars(cls) and "planes" not in vars(cls):
            cls.planes = None

    def planes(self, w_ref: np.ndarray, w_cand: np.ndarray, d: np.ndarray) -> np.ndarray:
        """The same distance from affine planes ``(3, 4, N, T)``
        (:func:`tweenkit.model.pose.world_planes`) with ``d`` ``(N,)``: ``(N, T)``."""
        scale = np.asarray(d, dtype=np.float64)[:, None]
        n, m = w_ref.shape[2:]
        out = np.empty((n, m))
        step = max(1, PLANE_BLOCK // max(n, 1))
        for lo in range(0, m, step):   # a block of samples at a time: its temporaries stay in cache
            cols = slice(lo, lo + step)
            diff = np.subtract(w_ref[..., cols], w_cand[..., cols])
            worst = gap = sq = None
            for axis in range(3):
                for i in range(3):
                    gap = np.multiply(diff[i, axis], scale, out=gap)
                    gap += diff[i, 3]
                    if i == 0:
                        sq = np.multiply(gap, gap, out=sq)
                    else:
                        gap *= gap
                        sq += gap
                worst = sq.copy() if worst is None else np.maximum(worst, sq, out=worst)
            np.sqrt(worst, out=out[:, cols])
        return out

    def __call__(self, w_ref: np.ndarray, w_cand: np.ndarray, d) -> np.ndarray:
        # p = W @ (d e_i, 1): column i of the linear part times d, plus the translation.
        diff = w_ref[..., :3, :] - w_cand[..., :3, :]
        shift = diff[..., 3]
        k = diff.ndim - 2
        scale = np.asarray(d, dtype=np.float64)[(...,) + (None,) * max(k - 1, 0)][..., None]  # d per node
        worst = None
        for axis in range(3):   # a column at a time: no (..., 3, 3) temporaries, no length-3 reduction
            gap = diff[..., axis] * scale
            gap += shift
            sq = np.einsum("...i,...i->...", gap, gap)
            worst = sq if worst is None else np.maximum(worst, sq, out=worst)
        return np.sqrt(worst, out=worst)


@dataclass
class ChannelError:
    animation: str
    animation_index: int
    node: str
    node_index: int
    path: str
    keys_in: int
    keys_out: int
    max_angle_deg: float | None
    mean_angle_deg: float | None
    rms_angle_deg: float | None
    worst_time: float | None
    #: None when the shell distance was not measured (``measure(world=False)``)
    max_distance: float | None
    distance_time: float | None
    shell_distance: float
    max_value_error: float | None = None
    #: weights channels only (None otherwise): :mod:`tweenkit.measurement.weights`, absolute weight units
    max_weight_error: float | None = None
    mean_weight_error: float | None = None
    rms_weight_error: float | None = None
    worst_target: int | None = None


@dataclass
class SkinError:
    animation: str
    animation_index: int
    node: str
    node_index: int
    skin: int
    vertices: int
    max_vertex_error: float
    time: float


@dataclass
class Report:
    reference: str
    candidate: str
    fps: float | None
    method: str | None
    channels: list[ChannelError] = field(default_factory=list)
    skins: list[SkinError] = field(default_factory=list)
    shell_distance: float | None = None
    metric: str = ShellMetric.name
    #: channels with no counterpart on the other side (:func:`tweenkit.measurement.matching.unmatched_channels`)
    unmatched: list[dict] = field(default_factory=list)
    #: animations with no counterpart (:func:`tweenkit.measurement.matching.unmatched_animations`)
    unmatched_animations: list[dict] = field(default_factory=list)

    @property
    def summary(self) -> dict:
        """The worst figures; a figure nothing measured is None (no rotation channel: no
        ``max_angle_deg``; no weights channel: no ``max_weight_error``)."""
        rot = [c for c in self.channels if c.max_angle_deg is not None]
        worst = max(rot, key=lambda c: c.max_angle_deg, default=None)
        far = max((c for c in self.channels if c.max_distance is not None), key=lambda c: c.max_distance,
                  default=None)
        skin = max(self.skins, key=lambda s: s.max_vertex_error, default=None)
        return {
            "channels": len(self.channels),
            "max_angle_deg": worst.max_angle_deg if worst else None,
            "max_distance": far.max_distance if far else None,
            "shell_distance": self.shell_distance,
            "metric": self.metric,
            "worst": ({"animation": worst.animation, "node": worst.node, "node_index": worst.node_index,
                       "path": worst.path, "time": worst.worst_time} if worst else None),
            "worst_distance": ({"animation": far.animation, "node": far.node, "node_index": far.node_index,
                                "time": far.distance_time} if far else None),
            "max_vertex_error": skin.max_vertex_error if skin else None,
            "worst_vertex": ({"animation": skin.animation, "node": skin.node, "time": skin.time}
                             if skin else None),
            **weight_summary(self.channels),
            "unmatched": len(self.unmatched),
            "unmatched_animations": len(self.unmatched_animations),
        }

    def to_dict(self) -> dict:
        # vars(), not dataclasses.asdict: the records hold plain values, and asdict's deep
        # copy is paid per channel.
        return {"reference": self.reference, "candidate": self.candidate, "fps": self.fps,
                "method": self.method, "channels": [dict(vars(c)) for c in self.channels],
                "skins": [dict(vars(s)) for s in self.skins], "unmatched": list(self.unmatched),
                "unmatched_animations": list(self.unmatched_animations), "summary": self.summary}


def weight_summary(channels: list[ChannelError]) -> dict:
    """``max_weight_error`` (absolute weight units) and ``worst_weight`` (animation, node, morph
    target index, time) of the worst weights channel; both None without weights channels."""
    morph = [c for c in channels if c.max_weight_error is not None]
    w = max(morph, key=lambda c: c.max_weight_error, default=None)
    return {"max_weight_error": w.max_weight_error if w else None,
            "worst_weight": ({"animation": w.animation, "node": w.node, "node_index": w.node_index,
                              "target": w.worst_target, "time": w.worst_time} if w else None)}


def _subtree_radius(scene: Scene, own: dict[int, float]) -> dict[int, float]:
    """Radius of all geometry below each node, in its own space, bounded through rest transforms."""

    nodes = scene.nodes
    if not nodes:
        return {}
    # Every node's rest matrix, its offset and its largest stretch, in one pass each.
    rest = stack_from_planes(rest_planes(scene, range(len(nodes))))
    offset = np.linalg.norm(rest[:, :3, 3], axis=1).tolist()
    stretch = np.linalg.norm(rest[:, :3, :3], 2, axis=(1, 2)).tolist()
    out: dict[int, float] = {}
    for i in reversed(topological(scene)):
        r = own.get(i, 0.0)
        for c in nodes[i].children:
            if out.get(c, 0.0) > 0:
                r = max(r, offset[c] + stretch[c] * out[c])
        out[i] = r
    return out


def _bind_space_radii(pos: np.ndarray, joints: np.ndarray, weights: np.ndarray, inverse_bind: np.ndarray,
                      chunk: int = 1 << 18) -> np.ndarray:
    """Per joint slot: the largest distance from the joint of a vertex it influences
    (weight > 0), in the joint's bind space (``IBM · v``); -1 for slots that move nothing.
    All influences at once (in chunks), not one pass over the vertices per slot."""
    out = np.full(len(inverse_bind), -1.0)
    v, k = np.nonzero(weights > 0)
    slot = joints[v, k].astype(np.int64)
    keep = (slot >= 0) & (slot < len(inverse_bind))
    v, slot = v[keep], slot[keep]
    for lo in range(0, len(v), chunk):
        s, vv = slot[lo:lo + chunk], v[lo:lo + chunk]
        m = inverse_bind[s]
        local = np.einsum("nij,nj->ni", m[:, :3, :3], pos[vv]) + m[:, :3, 3]
        np.maximum.at(out, s, np.sqrt(np.einsum("ni,ni->n", local, local)))
    return out


def default_shell_distances(scene: Scene) -> dict[int, float]:
    """Shell distance per node (see the module docstring), scene units."""
    doc = scene.document
    own: dict[int, float] = {}
    if doc is not None and hasattr(doc, "mesh_positions"):
        radius_of_mesh: dict[int, float] = {}
        for n in scene.nodes:
            if n.mesh is None:
                continue
            if n.mesh not in radius_of_mesh:
                v = doc.mesh_positions(n.mesh)
                radius_of_mesh[n.mesh] = float(np.linalg.norm(v, axis=1).max()) if len(v) else 0.0
            if n.skin is None:
                own[n.index] = max(own.get(n.index, 0.0), radius_of_mesh[n.mesh])
        for n in scene.nodes:
            if n.skin is None or n.mesh is None or not 0 <= n.skin < len(scene.skins):
                continue
            skin = scene.skins[n.skin]
            ibm = np.asarray(skin.inverse_bind)
            radius = _bind_space_radii(*doc.skinned_vertices(n.mesh), ibm)
            box = doc.undecoded_corners(n.mesh) if hasattr(doc, "undecoded_corners") else ()
            if len(box):  # Draco vertices not decoded: any joint may move them; their box bounds them
                local = np.einsum("jab,cb->jca", ibm[:, :3, :3], box) + ibm[:, None, :3, 3]
                radius = np.maximum(radius, np.linalg.norm(local, axis=2).max(axis=1))
            for slot, joint in enumerate(skin.joints):
                if slot < len(radius) and radius[slot] >= 0 and 0 <= joint < len(scene.nodes):
                    own[joint] = max(own.get(joint, 0.0), float(radius[slot]))
    sub = _subtree_radius(scene, own)
    return {i: (sub.get(i, 0.0) or FALLBACK_SHELL) for i in range(len(scene.nodes))}


def estimated_meshes(scene: Scene) -> int:
    """How many meshes of ``scene`` the measures so far took from POSITION min/max: Draco
    meshes DracoPy was not there to decode (:mod:`tweenkit.io.compression.draco`)."""
    return len(getattr(scene.document, "draco_estimated", ()))


def geometry_notes(scene: Scene) -> list[str]:
    """The note a command gives after measuring ``scene`` when :func:`estimated_meshes` is not
    0 (one line), else none."""
    n = estimated_meshes(scene)
    recounted = getattr(scene.document, "draco_recounted", None)
    return ([fallback_note(n)] if n else []) + ([recount_note(recounted)] if recounted else [])


def root_of(scene: Scene, node: int) -> int:
    """The top ancestor of ``node`` (a cycle, which readers refuse, stops the walk)."""
    seen = set()
    while scene.nodes[node].parent is not None and node not in seen:
        seen.add(node)
        node = scene.nodes[node].parent
    return node


def splits_by_subtree(scene: Scene, ref_tracks: dict) -> bool:
    """Whether an animation with these reference tracks ``{(node, path): Track}`` is
    measured per root subtree: when the size bound of its dense set (the reference's
    keys and as many midpoints, plus the grid) times its animated nodes exceeds
    :data:`SPLIT_BUDGET` node-samples.

    The reference alone decides, so every comparison against one source splits alike
    (``tweenkit reduce`` verifies on the very sets ``measure`` samples). A bound, not
    the set itself: deciding must not cost the sort it is meant to spare.
    """
    nodes = {n for n, _ in ref_tracks}
    if len(nodes) < 2:
        return False
    tracks = ref_tracks.values()
    span = max(t.end for t in tracks) - min(t.start for t in tracks)
    samples = 2 * sum(t.keys for t in tracks) + DENSE_RATE * span + 1
    return samples * len(nodes) > SPLIT_BUDGET


def _sample_groups(scene: Scene, channels: list, nodes: list, split: bool) -> list[tuple[set, list]]:
    """``(channels, nodes)`` groups measured on dense sets of their own.

    One group (the animation's whole dense set) unless ``split``
    (:func:`splits_by_subtree`); then one group per root subtree. A node's
    error depends only on the curves of its own chain (itself and its
    ancestors), so its subtree's keys, midpoints and grid are the whole dense
    set it needs; the keys of unrelated subtrees only add samples. Without the
    split, thousands of channels with distinct key times make the union (and
    the cost) grow with the square of the channel count.
    """
    if not split:
        return [(set(channels), nodes)]
    groups: dict[int, tuple[set, list]] = {}
    top = roots(scene)
    for n in nodes:
        groups.setdefault(top[n], (set(), []))[1].append(n)
    for key in channels:
        groups[top[key[0]]][0].add(key)
    return list(groups.values())


def _chunk(rows: int) -> int:
    """Samples per chunk for world planes of ``rows`` rows."""
    return max(64, min(CHUNK, SAMPLE_BUDGET // max(1, rows)))


def _plan(reference: Scene, nodes: list, ref_tracks: dict, cand_tracks: dict):
    """The world plan of a comparison: ``nodes`` measured, the nodes either side animates
    moving (still ancestors folded into constant offsets, :func:`world_plan`)."""
    return world_plan(reference, nodes, moving={n for n, _ in ref_tracks} | {n for n, _ in cand_tracks})


def _measure_group(reference: Scene, ref_tracks: dict, cand_tracks: dict, channels: list, nodes: list,
                   t: np.ndarray, shells: dict, metric) -> tuple[dict, dict]:
    """Errors of ``channels`` and shell distances of ``nodes`` over the samples ``t``:
    ``{channel: (max, time, mean, rms)}`` and ``{node: (max distance, time)}``.

    ``t`` is an array, or a function ``t(size)`` yielding the samples in pieces of
    ``size`` (:func:`tweenkit.model.sampling.dense_chunks`: the set is never held whole)."""
    stats = _Rows(len(channels))
    dist = _Rows(len(nodes))
    node_shells = np.array([shells[n] for n in nodes], dtype=np.float64)
    rot_rows = [k for k, key in enumerate(channels) if key[1] == "rotation"]
    vec_rows: dict[int, list[int]] = {}
    plan = _plan(reference, nodes, ref_tracks, cand_tracks)
    pick = [plan.row[n] for n in nodes]
    ref_const, ref_live = _split_constant(ref_tracks)
    cand_const, cand_live = _split_constant(cand_tracks)
    # Chunks bound the (3, 4, rows, samples) world planes: the measured nodes and the rows
    # the plan keeps above them.
    chunk = _chunk(len(plan.order))
    pieces = (t[lo:lo + chunk] for lo in range(0, len(t), chunk)) if isinstance(t, np.ndarray) else t(chunk)

    def piece(tc):
        """``(tc, errors (channels, T), distances (nodes, T))`` of one chunk; chunks are
        independent (the first, in this thread, also sorts the vector rows by width)."""
        ref_vals = _evaluate(ref_live, ref_const, tc)
        cand_vals = _evaluate(cand_live, cand_const, tc)
        rv = [ref_vals[key] if key in ref_vals else values_at(reference, ref_tracks, key, tc) for key in channels]
        cv = [cand_vals[key] if key in cand_vals else values_at(reference, cand_tracks, key, tc) for key in channels]
        err = np.empty((len(channels), len(tc)))
        if rot_rows:
            err[rot_rows] = np.degrees(Q.angle(np.stack([rv[k] for k in rot_rows]),
                                               np.stack([cv[k] for k in rot_rows])))
        if not sorted_rows:
            for k, key in enumerate(channels):
                if key[1] != "rotation":
                    vec_rows.setdefault(min(rv[k].shape[1], cv[k].shape[1]), []).append(k)
            sorted_rows.append(True)
        for width, ks in vec_rows.items():
            diff = np.stack([rv[k][:, :width] for k in ks]) - np.stack([cv[k][:, :width] for k in ks])
            np.abs(diff, out=diff)
            err[ks] = np.maximum.reduce(diff, axis=2) if width > 4 else _column_max(diff)
        if not nodes:   # no shell distance asked for
            return tc, err, np.empty((0, len(tc)))
        return tc, err, _distances(reference, ref_tracks, cand_tracks, tc, nodes, ref_vals, cand_vals, plan,
                                   pick, node_shells, metric)

    sorted_rows: list = []
    # Chunks in order (the running max keeps the first time it occurs, the sums add in order),
    # worked on threads: the same figures with one thread or several.
    for tc, err, d in ordered_map(piece, pieces):
        stats.add(err, tc)
        dist.add(d, tc)
    s, dd = stats.result(), dist.result()
    return ({key: (s.max[k], s.time[k], s.mean[k], s.rms[k]) for k, key in enumerate(channels)},
            {n: (dd.max[j], dd.time[j]) for j, n in enumerate(nodes)})


def _distances(reference: Scene, ref_tracks: dict, cand_tracks: dict, tc: np.ndarray, nodes: list,
               ref_vals: dict, cand_vals: dict, plan, pick: list, node_shells: np.ndarray, metric) -> np.ndarray:
    """The shell errors ``(nodes, T)`` of one chunk of samples ``tc``, both sides' world
    transforms on one plan (the same rows), as planes when the metric takes them."""
    planar = getattr(metric, "planes", None)
    if planar is not None:
        _, p_ref = world_planes(reference, ref_tracks, tc, nodes, ref_vals, plan)
        _, p_cand = world_planes(reference, cand_tracks, tc, nodes, cand_vals, plan)
        if len(nodes) < p_ref.shape[2]:   # ancestors carried along but not measured
            return planar(p_ref[:, :, pick], p_cand[:, :, pick], node_shells)
        by_row = np.empty(len(nodes))
        by_row[pick] = node_shells
        return planar(p_ref, p_cand, by_row)[pick]
    _, w_ref = world_stack(reference, ref_tracks, tc, nodes, ref_vals, plan)
    _, w_cand = world_stack(reference, cand_tracks, tc, nodes, cand_vals, plan)
    stacked = getattr(metric, "stacked", False)
    if stacked and len(nodes) == len(w_ref):
        # Every row is measured: the whole stacks, then the rows in ``nodes`` order
        # (gathering (N, T, 4, 4) first would copy both stacks).
        by_row = np.empty(len(nodes))
        by_row[pick] = node_shells
        return metric(w_ref, w_cand, by_row)[pick]
    if stacked:
        return metric(w_ref[pick], w_cand[pick], node_shells)
    return np.stack([metric(w_ref[r], w_cand[r], s) for r, s in zip(pick, node_shells)])


def node_distances(reference: Scene, ref_tracks: dict, cand_tracks: dict, nodes: list, t: np.ndarray,
                   shells: dict, metric: ShellMetric | None = None) -> dict[int, tuple[float, float]]:
    """Largest shell error of each of ``nodes`` over the samples ``t`` and its time:
    ``{node: (distance, seconds)}``, as :func:`measure` computes it (tracks keyed
    ``(node, path)`` in ``reference``'s node space)."""
    return _measure_group(reference, ref_tracks, cand_tracks, [], list(nodes), t, shells,
                          metric or ShellMetric())[1]


def measure(reference: Scene, candidate: Scene, *, shell_distance: float | None = None,
            fps: float | None = None, method: str | None = None, metric: ShellMetric | None = None,
            skinned: bool = True, world: bool = True, dense: bool = False) -> Report:
    """Compare ``candidate`` with ``reference`` animation by animation, paired as
    :mod:`tweenkit.measurement.matching` says (by name; by index only when both are unnamed).

    Without ``world`` the shell distances are not measured (``max_distance`` and
    ``distance_time`` None): a comparison of arc and piecewise-linear curves then samples no
    dense set at all. ``dense`` is the reference path: every figure from the dense samples,
    as before the exact figures (the tests and tests/bench/arc_vs_dense.py compare with it)."""
    metric = metric or ShellMetric()
    report = Report(str(reference.path), str(candidate.path), fps, method,
                    shell_distance=shell_distance, metric=metric.name)
    nodes_met = node_map(reference, candidate)
    report.unmatched = unmatched_channels(reference, candidate, nodes_met)
    report.unmatched_animations = unmatched_animations(reference, candidate, nodes_met)
    shells = ({i: float(shell_distance) for i in range(len(reference.nodes))} if shell_distance is not None
              else default_shell_distances(reference))
    for a, b in match_animations(reference, candidate, nodes_met):
        if b is None:
            continue  # listed in report.unmatched_animations, every channel of it in report.unmatched
        # A channel of a node with no counterpart is listed as unmatched, never measured against
        # a node it does not belong to.
        ref_tracks = {k: v for k, v in channel_map(a).items() if k[0] in nodes_met}
        cand_tracks = tracks_in_reference_space(b, nodes_met)
        keys = [t.times for t in ref_tracks.values()] + [t.times for t in cand_tracks.values()]
        if not keys:
            continue
        channels = sorted(set(ref_tracks) | set(cand_tracks))
        nodes = sorted({n for n, _ in channels})
        split = splits_by_subtree(reference, ref_tracks)
        holds = Holdings(animation_keys(ref_tracks, cand_tracks), skinned_vertex_count(reference) if skinned else 0)
        _check_budget(reference, a, ref_tracks, cand_tracks, channels, nodes, split, holds)
        t = None if split else partial(dense_chunks, keys)
        per_channel: dict = {}
        per_node: dict = {}
        per_weights: dict = {}
        def group(g):
            g_channels, g_nodes = g
            sub_ref = {k: v for k, v in ref_tracks.items() if k in g_channels}
            sub_cand = {k: v for k, v in cand_tracks.items() if k in g_channels}
            tg = t if not split else partial(
                dense_chunks, [v.times for v in sub_ref.values()] + [v.times for v in sub_cand.values()])
            exact = {} if dense else _exact_stats(reference, sub_ref, sub_cand, sorted(g_channels))
            rest = [k for k in sorted(g_channels) if k not in exact]
            s, dd = {}, {}
            if rest or world:
                # The dense set, for the curves with no exact figures and the shell distances
                # (which need every track's values: the world transforms compose them all).
                if not world:
                    sub_ref = {k: v for k, v in sub_ref.items() if k in rest}
                    sub_cand = {k: v for k, v in sub_cand.items() if k in rest}
                s, dd = _measure_group(reference, sub_ref, sub_cand, rest, g_nodes if world else [], tg,
                                       shells, metric)
            s.update(exact)
            return s, dd, weight_errors(sub_ref, sub_cand, sorted(g_channels), tg)

        for s, dd, w in in_threads(group, _sample_groups(reference, channels, nodes, split)):
            per_channel.update(s)
            per_node.update(dd)
            per_weights.update(w)
        for key in channels:
            node, path = key
            (e_max, e_time, e_mean, e_rms), (d_max, d_time) = per_channel[key], per_node.get(node, (None, None))
            rot = path == "rotation"
            w = per_weights.get(key)
            report.channels.append(ChannelError(
                animation=a.label, animation_index=a.index, node=reference.node_name(node), node_index=node,
                path=path, keys_in=ref_tracks[key].keys if key in ref_tracks else 0,
                keys_out=cand_tracks[key].keys if key in cand_tracks else 0,
                max_angle_deg=e_max if rot else None, mean_angle_deg=e_mean if rot else None,
                rms_angle_deg=e_rms if rot else None, worst_time=w.time if w else e_time,
                max_distance=d_max, distance_time=d_time, shell_distance=shells[node],
                max_value_error=None if rot else e_max, **_weight_fields(w)))
        if skinned:
            report.skins.extend(_skin_errors(reference, a, ref_tracks, cand_tracks, holds))
    return report


def _curve(scene: Scene, tracks: dict, key):
    """The curve of ``key`` as :func:`values_at` evaluates it: its track, or the node's rest
    value of ``key[1]`` as an array (None when it has none)."""
    curve = tracks.get(key)
    if curve is None:
        rest = _rest_value(scene.nodes[key[0]], key[1])
        curve = None if rest is None else np.asarray(rest, dtype=np.float64)
    return curve


def _rest_value(node, path: str):
    """A node's rest rotation, translation or scale (None for other paths, e.g. weights)."""
    return {"rotation": node.rotation, "translation": node.translation, "scale": node.scale}.get(path)


def _arc_curve(scene: Scene, tracks: dict, key):
    """:func:`_curve`, or None when it is not an arc (:func:`tweenkit.model.arcs.is_arc`)."""
    curve = _curve(scene, tracks, key)
    return curve if curve is not None and is_arc(curve) else None


def _vector_curve(scene: Scene, tracks: dict, key):
    """:func:`_curve`, or None when it is not piecewise linear of width 3
    (:func:`tweenkit.model.arcs.is_linear`)."""
    curve = _curve(scene, tracks, key)
    if curve is None or not is_linear(curve):
        return None
    return curve if (curve.shape if isinstance(curve, np.ndarray) else curve.values.shape[1:]) == (3,) else None


def _exact_stats(reference: Scene, ref_tracks: dict, cand_tracks: dict, channels: list) -> dict:
    """``{channel: (max, time, mean, rms)}`` without dense samples, for the channels whose two
    curves allow it, over the range of the group's dense set (its keys' range):

    * rotations whose curves are arcs (:func:`tweenkit.model.arcs.is_arc`): the certified
      largest angle (:func:`~tweenkit.model.arcs.largest_angles`, within
      :data:`tweenkit.maths.arc_bounds.TOLERANCE` of the supremum, where a 240 Hz grid can
      miss up to half a step at the curves' summed speed) and the time averages of the angle
      and its square (:func:`~tweenkit.model.arcs.angle_averages`; the dense figures were
      sample means, weighted towards keys and midpoints);
    * translations and scales that are piecewise linear: the exact largest component
      difference (:func:`~tweenkit.model.arcs.largest_differences`); no mean or RMS is
      reported for them.

    The other channels (CUBICSPLINE, weights, USD's other curve types, single-time groups)
    are not in the result: the dense samples measure them."""
    keys = [tr.times for tr in ref_tracks.values()] + [tr.times for tr in cand_tracks.values()]
    keys = [k for k in keys if len(k)]
    if not keys:
        return {}
    lo = min(float(np.min(k)) for k in keys)
    hi = max(float(np.max(k)) for k in keys)
    if not hi > lo:
        return {}
    rot, rot_keys, vec, vec_keys = [], [], [], []
    for key in channels:
        if key[1] == "rotation":
            ref, cand = _arc_curve(reference, ref_tracks, key), _arc_curve(reference, cand_tracks, key)
            if ref is not None and cand is not None:
                rot.append((ref, cand))
                rot_keys.append(key)
        elif key[1] in ("translation", "scale"):
            ref, cand = _vector_curve(reference, ref_tracks, key), _vector_curve(reference, cand_tracks, key)
            if ref is not None and cand is not None:
                vec.append((ref, cand))
                vec_keys.append(key)
    out = {}
    for key, top, avg in zip(rot_keys, largest_angles(rot, lo, hi), angle_averages(rot, lo, hi)):
        if top is not None and avg is not None:
            out[key] = (top[0], top[1], avg[0], avg[1])
    for key, top in zip(vec_keys, largest_differences(vec, lo, hi)):
        if top is not None:
            out[key] = (top[0], top[1], None, None)
    return out


def _weight_fields(w: WeightError | None) -> dict:
    """The weight columns of a channel row from its :class:`WeightError` (all None for other paths)."""
    if w is None:
        return {}
    return {"max_weight_error": w.max, "mean_weight_error": w.mean, "rms_weight_error": w.rms,
            "worst_target": w.target}


def _check_budget(reference: Scene, anim: Animation, ref_tracks: dict, cand_tracks: dict, channels: list,
                  nodes: list, split: bool, holds: Holdings | None = None) -> None:
    """Refuse, before any sample is made, a measurement of more than the budget's samples:
    dense times (the exact union each group samples, :func:`dense_size`) x (curves compared +
    nodes carried through the hierarchy), plus the chunked passes over each depth level, per
    sample group (chunked work: memory is bounded by :data:`CHUNK`, the limit and what the
    input ``holds`` bound the time)."""

    total, times, width_all, rows_all, levels = 0, 0, 0, 0, 0
    for g_channels, g_nodes in _sample_groups(reference, channels, nodes, split):
        keys = [v.times for k, v in ref_tracks.items() if k in g_channels] + \
            [v.times for k, v in cand_tracks.items() if k in g_channels]
        n_t = dense_size(keys)
        width = sum(curves(ref_tracks.get(k) or cand_tracks.get(k), k[1]) for k in g_channels)
        plan = _plan(reference, g_nodes, {k: None for k in g_channels}, {})
        rows = len(plan.order)
        # Each depth level is one product per chunk of samples, whatever its width: a chain
        # of moving nodes costs its depth in numpy calls, counted at LEVEL_SAMPLES each.
        chunks = -(-n_t // _chunk(rows))
        total += n_t * (width + rows) + len(plan.levels) * chunks * LEVEL_SAMPLES
        width_all += width
        rows_all += rows
        levels = max(levels, len(plan.levels))
        times = max(times, n_t)

    check(reference.path, animation_where(anim), total,
          f"error metrics: ({width_all:,} curve(s) + {rows_all:,} node(s) in {levels:,} depth level(s)) x up to "
          f"{times:,} dense samples ({DENSE_RATE:g} Hz over {anim.end - anim.start:g} s, keys and midpoints)",
          "shorten the animation's time range", holds=holds)


def _column_max(a: np.ndarray) -> np.ndarray:
    """``a.max(axis=-1)`` for a short last axis, as elementwise maxima (much faster)."""
    out = a[..., 0].copy()
    for i in range(1, a.shape[-1]):
        np.maximum(out, a[..., i], out=out)
    return out


class _Rows:
    """Running per-row max (with its time, the first where it occurs), mean and RMS of
    errors ``(rows, samples)`` added chunk by chunk."""

    def __init__(self, rows: int):
        self.max = np.zeros(rows)
        self.time = np.full(rows, np.nan)
        self.n = 0
        self.sum = np.zeros(rows)
        self.sq = np.zeros(rows)

    def add(self, e: np.ndarray, t: np.ndarray):
        if e.shape[1] == 0:
            return
        i = np.argmax(e, axis=1)
        top = e[np.arange(len(e)), i]
        better = np.isnan(self.time) | (top > self.max)
        self.max[better] = top[better]
        self.time[better] = t[i[better]]
        self.n += e.shape[1]
        self.sum += e.sum(axis=1)
        self.sq += np.einsum("ij,ij->i", e, e)

    def result(self):
        """Plain floats per row: ``.max``, ``.time`` (None without samples), ``.mean``, ``.rms``."""

        n = max(self.n, 1)
        return SimpleNamespace(max=self.max.tolist(),
                               time=[None if np.isnan(x) else x for x in self.time.tolist()],
                               mean=(self.sum / n).tolist(), rms=np.sqrt(self.sq / n).tolist())


def _split_constant(tracks: dict) -> tuple[dict, dict]:
    """``({key: value}, {key: Track})``: the tracks whose curve is one value everywhere
    (STEP or LINEAR with every key equal: a player returns that key at any time), and
    the rest. A quarter of the corpus's track samples are such curves (baked rest
    poses); they need no bracketing and no interpolation. Tested a value width at a
    time over all keys at once."""
    const, live = {}, {}
    by_width: dict[int, list] = {}
    for key, tr in tracks.items():
        if type(tr) is Track and tr.interpolation != "CUBICSPLINE" and len(tr.values):
            by_width.setdefault(tr.values.shape[1], []).append((key, tr))
        else:
            live[key] = tr
    for group in by_width.values():
        values = np.concatenate([tr.values for _, tr in group])
        lens = np.fromiter((len(tr.values) for _, tr in group), dtype=np.int64, count=len(group))
        starts = np.zeros(len(group), dtype=np.int64)
        np.cumsum(lens[:-1], out=starts[1:])
        same = (values == np.repeat(values[starts], lens, axis=0)).all(axis=1)
        flat = np.logical_and.reduceat(same, starts).tolist()
        for (key, tr), is_flat in zip(group, flat):
            if is_flat:
                const[key] = tr.values[0].astype(np.float64)
            else:
                live[key] = tr
    return const, live


def _evaluate(live: dict, const: dict, t: np.ndarray) -> dict:
    """Both halves of :func:`_split_constant` at ``t``; constant ones as read-only broadcasts."""
    out = evaluate_tracks(live, t)
    for key, v in const.items():
        out[key] = np.broadcast_to(v, (len(t), len(v)))
    return out


def values_at(scene: Scene, tracks: dict, key, t: np.ndarray) -> np.ndarray:
    """The values of ``tracks[key]`` (``key = (node, path)``) at ``t``; the node's rest value where it is not animated."""
    track = tracks.get(key)
    if track is not None:
        return track.evaluate(t)
    rest = _rest_value(scene.nodes[key[0]], key[1])
    if rest is None:  # weights without a rest value in the scene model: the mesh defaults, unknown here
        other = next(iter(tracks.values()), None)
        rest = np.zeros(other.values.shape[1] if other is not None else 1)
    return np.broadcast_to(rest, (len(t), len(rest)))


def _skin_influences(doc, mesh: int, skin: int, n_joints: int):
    """Per joint slot: (vertex indices, weights) of the vertices it moves, and homogeneous
    positions ``(V, 4)``; cached per mesh and skin."""
    cache = getattr(doc, "_geometry", {})
    key = ("skin-influences", mesh, skin)
    if key not in cache:
        pos, joints, weights = doc.skinned_vertices(mesh)
        joints = np.clip(joints, 0, n_joints - 1)
        # (vertex, joint) pairs with their summed weights: a joint listed twice for one
        # vertex counts once, with both weights.
        pair = (np.arange(len(pos))[:, None] * n_joints + joints).ravel()
        uniq, inverse = np.unique(pair, return_inverse=True)
        summed = np.bincount(inverse, weights=weights.ravel(), minlength=len(uniq))
        keep = summed != 0
        v_idx, flat_j, flat_w = uniq[keep] // n_joints, uniq[keep] % n_joints, summed[keep]
        order = np.argsort(flat_j, kind="stable")
        bounds = np.searchsorted(flat_j[order], np.arange(n_joints + 1))
        per_joint = [(v_idx[order[bounds[j]:bounds[j + 1]]], flat_w[order[bounds[j]:bounds[j + 1]]])
                     for j in range(n_joints)]
        cache[key] = (per_joint, np.concatenate([pos, np.ones((len(pos), 1))], axis=1))
    return cache[key]


def _skinned_nodes(scene: Scene) -> list:
    """The nodes whose mesh is skinned by a skin the scene has."""
    return [n for n in scene.nodes if n.skin is not None and n.mesh is not None and 0 <= n.skin < len(scene.skins)]


def skinned_vertex_count(scene: Scene) -> int:
    """Skinned vertices the vertex metric carries (every skinned node's mesh, once per node)."""
    doc = scene.document
    if doc is None or not hasattr(doc, "skinned_vertices"):
        return 0
    return sum(int(doc.skinned_vertices(n.mesh)[0].shape[0]) for n in _skinned_nodes(scene))


def _skin_errors(scene: Scene, anim: Animation, ref_tracks: dict, cand_tracks: dict,
                 holds: Holdings | None = None) -> list[SkinError]:
    """Largest skinned-vertex displacement per skinned node over every key and midpoint,
    streamed: :data:`SKIN_SAMPLES` vertex-samples a chunk, so memory is bounded by the chunk
    whatever the mesh and the take (chunked work for the budget)."""
    doc = scene.document
    out = []
    if doc is None or not hasattr(doc, "skinned_vertices"):
        return out
    keys = [tr.times for tr in ref_tracks.values()] + [tr.times for tr in cand_tracks.values()]
    skinned = _skinned_nodes(scene)
    joints_all = sorted({j for n in skinned for j in scene.skins[n.skin].joints if 0 <= j < len(scene.nodes)})
    if not joints_all or not keys:
        return out

    n_t = dense_size(keys, rate=0.0)
    verts = sum(int(doc.skinned_vertices(n.mesh)[0].shape[0]) for n in skinned)
    check(scene.path, animation_where(anim), n_t * (verts + len(joints_all)),
          f"skinned-vertex error: ({verts:,} skinned vertices + {len(joints_all):,} joints) x {n_t:,} "
          "key and midpoint times", "reduce the keys (`tweenkit reduce`) first", holds=holds)
    by_skin: dict[int, list] = {}
    for n in skinned:
        if scene.skins[n.skin].joints and all(0 <= j < len(scene.nodes) for j in scene.skins[n.skin].joints):
            by_skin.setdefault(n.skin, []).append(n)
    # Per skin: the meshes bound to it side by side, their influences grouped by joint slot.
    skins = []
    for skin_index, members in by_skin.items():
        parts = [_skin_influences(doc, n.mesh, skin_index, len(scene.skins[skin_index].joints)) for n in members]
        sizes = [len(h) for _, h in parts]
        if not sum(sizes):
            continue
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
        homog = np.concatenate([h for _, h in parts])
        slots = []
        for slot in range(len(scene.skins[skin_index].joints)):
            v = np.concatenate([pj[slot][0] + st for (pj, _), st in zip(parts, starts)])
            if len(v):
                slots.append((slot, v, np.concatenate([pj[slot][1] for pj, _ in parts])))
        skins.append((skin_index, members, starts, sizes, homog, slots))
    if not skins:
        return out

    def piece(t):
        """Per skinned node of each skin: (largest error, its time) over this chunk."""
        w_ref = world_matrices(scene, ref_tracks, t, joints_all, evaluate_tracks(ref_tracks, t))
        w_cand = world_matrices(scene, cand_tracks, t, joints_all, evaluate_tracks(cand_tracks, t))
        found = []
        for skin_index, members, starts, sizes, homog, slots in skins:
            skin = scene.skins[skin_index]
            d_joint = np.stack([(w_ref[j] - w_cand[j]) @ skin.inverse_bind[s]
                                for s, j in enumerate(skin.joints)], axis=1)[:, :, :3, :]  # (T, J, 3, 4)
            # Σ_k w_k ΔJ_{j_k} v joint by joint over the vertices each joint moves, so the cost
            # is per influence, not per vertex and joint.
            # Vertex-major (V, T * 3): fancy indexing picks whole rows. Each slot's term
            # (w v) · ΔJ as four broadcast products over the homogeneous coordinates: with an
            # inner dimension of 4, 2.6x faster than einsum or a matrix product.
            disp = np.zeros((len(homog), len(t) * 3))
            for slot, v, wts in slots:
                h = wts[:, None] * homog[v]
                m = np.ascontiguousarray(d_joint[:, slot].reshape(-1, 4).T)     # (4, T * 3)
                term = h[:, 0:1] * m[0]
                for k in range(1, 4):
                    term += h[:, k:k + 1] * m[k]
                # A vertex appears once per joint (duplicates were merged), so += is safe.
                disp[v] += term
            disp *= disp
            err = np.sqrt(disp.reshape(len(homog), len(t), 3).sum(axis=2))          # (V, T)
            for st, size in zip(starts, sizes):
                e = err[st:st + size].max(axis=0) if size else np.zeros(len(t))
                i = int(np.argmax(e))
                found.append((float(e[i]), float(t[i])))
        return found

    rows = sum(len(h) for *_, h, _ in skins) + len(joints_all)
    best: list = []
    # Chunks in order: a later chunk replaces a row only when it is strictly worse, so the
    # time reported is the first where the largest error occurs, as over the whole set.
    for found in ordered_map(piece, dense_chunks(keys, max(1, SKIN_SAMPLES // rows), rate=0.0)):
        best = found if not best else [f if f[0] > b[0] else b for f, b in zip(found, best)]
    k = 0
    for skin_index, members, starts, sizes, *_ in skins:
        for n, size in zip(members, sizes):
            if size:
                out.append(SkinError(anim.label, anim.index, scene.node_name(n.index), n.index, skin_index,
                                     size, best[k][0], best[k][1]))
            k += 1
    out.sort(key=lambda e: e.node_index)
    return out
