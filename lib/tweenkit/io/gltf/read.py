"""glTF 2.0 (``.gltf``, ``.glb``, or a ``pygltflib.GLTF2``) -> :class:`~tweenkit.model.scene.Scene`.

The document (:mod:`tweenkit.io.gltf.document`) is read into nodes, animations
of tracks and skins here, with numpy, in a few vectorized passes over the
accessor table. Every failure is an :class:`~tweenkit.errors.InputError` naming
the file and the JSON pointer.
"""
from __future__ import annotations

import gc
import re
from contextlib import contextmanager
from itertools import chain, repeat
from typing import NamedTuple

import numpy as np

from tweenkit import budget
from tweenkit.errors import InputError
from tweenkit.io.gltf import accessors as A
from tweenkit.io.gltf.document import GltfDocument, JsonView, load_document, load_gltf2
from tweenkit.io.gltf.scenes import default_roots
from tweenkit.maths import quat as Q
from tweenkit.model.curves import INTERPOLATIONS, Track
from tweenkit.model.scene import Animation, Channel, Node, PassThrough, Scene, Skin

#: Rotation keys closer than this to unit length are used as stored (float32 rounding).
UNIT_SLACK = 1e-6

#: KHR_animation_pointer targets that are node properties tweenkit resamples.
NODE_POINTER = re.compile(r"^/nodes/(\d+)/(rotation|translation|scale|weights)$")


def _vec(j: JsonView, obj: dict, key: str, n: int, default, where: str) -> np.ndarray:
    value = obj.get(key)
    if value is None:
        return np.array(default, dtype=np.float64)
    try:
        arr = np.asarray(value, dtype=np.float64).reshape(-1)
    except OverflowError:   # a JSON integer beyond float64 (json.loads keeps it exact)
        j.fail(f"{where}/{key}", f"expected {n} finite numbers, got an integer too large for a float")
    except (TypeError, ValueError):
        j.fail(f"{where}/{key}", f"expected {n} numbers, got {value!r}")
    if arr.size != n or not np.all(np.isfinite(arr)):
        j.fail(f"{where}/{key}", f"expected {n} finite numbers, got {value!r}")
    return arr


def _nodes(doc: GltfDocument) -> list[Node]:
    """The node table with rest transforms and parents. The common case (every field
    well-formed) is read in a few vectorized passes; anything unusual goes through
    :func:`_nodes_checked`, which reports the first problem in file order."""
    items = doc.raw.get("nodes")
    if isinstance(items, list):
        budget.check_nodes(doc.path, len(items))   # before one node is built
    nodes = _nodes_fast(doc)
    return nodes if nodes is not None else _nodes_checked(doc)


#: Files with at most this many nodes read them one at a time: the vectorized passes
#: cost a few dozen numpy calls whatever the count.
FEW_NODES = 32


class _Unusual(Exception):
    """A fast path met something it leaves to the checked path (never escapes this module)."""


#: Marks a key a node does not have (a JSON null is a value, and an invalid one).
_ABSENT = object()


def _index_column(items: list[dict], key: str) -> list:
    """Optional index ``key`` of each object: the int (≥ 0), or None when absent."""
    col = [o.get(key, _ABSENT) for o in items]
    kinds = set(map(type, col))
    if not kinds <= {int, object}:
        raise _Unusual
    if int in kinds and min(v for v in col if v is not _ABSENT) < 0:
        raise _Unusual
    return [None if v is _ABSENT else v for v in col] if object in kinds else col


def _vector_rows(items: list[dict], key: str, default: list) -> list[np.ndarray]:
    """Optional vector ``key`` (len(default) finite numbers) of each object, one float64
    row view per object (a fresh default row when absent), converted in one numpy call."""
    n = len(default)
    out = np.empty((len(items), n))
    out[:] = default
    col = [o.get(key) for o in items]
    have = [i for i, v in enumerate(col) if v is not None]
    if have:
        vals = [col[i] for i in have]
        if set(map(type, vals)) != {list} or any(len(v) != n for v in vals) \
                or not set(map(type, chain.from_iterable(vals))) <= {int, float}:
            raise _Unusual
        try:
            arr = np.array(vals, dtype=np.float64)
        except OverflowError:  # an integer beyond float64
            raise _Unusual from None
        if not np.isfinite(arr).all():
            raise _Unusual
        out[have] = arr
    return list(out)


def _morph_targets(meshes: list, mesh: int) -> int:
    """The most morph targets any primitive of ``mesh`` has (0 for a missing mesh)."""
    if not (mesh < len(meshes) and isinstance(meshes[mesh], dict)):
        return 0
    prims = meshes[mesh].get("primitives", [])
    if type(prims) is not list:
        raise _Unusual
    targets = 0
    for p in prims:
        if isinstance(p, dict):
            t = p.get("targets", [])
            if type(t) is not list:
                raise _Unusual
            targets = max(targets, len(t))
    return targets


def _parents(children: list[list[int]]) -> list[int | None] | None:
    """Each node's parent, or None when the children lists are not a forest
    (an index out of range, a node with two parents, or a loop)."""
    n = len(children)
    try:
        flat = np.fromiter(chain.from_iterable(children), dtype=np.int64)
    except OverflowError:  # an index beyond 64 bits
        return None
    parent = np.full(n, -1, dtype=np.int64)
    if flat.size:
        if flat.min() < 0 or flat.max() >= n:
            return None
        owner = np.repeat(np.arange(n), [len(c) for c in children])
        parent[flat] = owner
        if not np.array_equal(parent[flat], owner):  # a second parent overwrote the first
            return None
        # Pointer doubling: after k rounds up[i] is the 2**k-th ancestor; every chain of a
        # forest ends within n steps, so anything still pointing somewhere sits on a loop.
        up = parent
        for _ in range(n.bit_length()):
            up = np.where(up >= 0, up[np.maximum(up, 0)], -1)
        if (up >= 0).any():
            return None
    return [None if p < 0 else p for p in parent.tolist()]


def _nodes_fast(doc: GltfDocument) -> list[Node] | None:
    """:func:`_nodes_checked`'s result for well-formed nodes, or None for anything unusual."""
    raw = doc.raw
    items, meshes = raw.get("nodes", []), raw.get("meshes", [])
    if type(items) is not list or len(items) <= FEW_NODES or type(meshes) is not list \
            or not all(type(n) is dict for n in items):
        return None
    try:
        names = [n.get("name", "") for n in items]
        if not set(map(type, names)) <= {str, type(None)}:
            return None
        children = [n.get("children", []) for n in items]
        if not set(map(type, children)) <= {list} or not set(map(type, chain.from_iterable(children))) <= {int}:
            return None
        mesh, skin = _index_column(items, "mesh"), _index_column(items, "skin")
        targets = {m: _morph_targets(meshes, m) for m in set(mesh) - {None}}
        translation = _vector_rows(items, "translation", [0.0, 0.0, 0.0])
        rotation = _vector_rows(items, "rotation", [0.0, 0.0, 0.0, 1.0])
        scale = _vector_rows(items, "scale", [1.0, 1.0, 1.0])
        matrix = [None] * len(items)
        j = doc.json
        for i, n in enumerate(items):
            if n.get("matrix") is not None:  # rare: one at a time, as the checked path does
                m = _vec(j, n, "matrix", 16, None, f"/nodes/{i}").reshape(4, 4).T  # column-major in the file
                matrix[i] = None if np.allclose(m, np.eye(4)) else m
    except (_Unusual, InputError):
        return None
    parents = _parents(children)
    if parents is None:
        return None
    targets[None] = 0
    return [Node(index=i, name=name or "", parent=parent, children=list(ch), translation=t, rotation=r, scale=s,
                 matrix=m, mesh=me, skin=sk, morph_targets=targets[me])
            for i, (name, parent, ch, t, r, s, m, me, sk) in enumerate(
                zip(names, parents, children, translation, rotation, scale, matrix, mesh, skin))]


def _nodes_checked(doc: GltfDocument) -> list[Node]:
    """Nodes one at a time with every check, raising the first problem in file order."""
    j = doc.json
    meshes = j.list(doc.raw, "meshes", "")
    nodes = []
    for i, n in enumerate(j.list(doc.raw, "nodes", "")):
        nw = f"/nodes/{i}"
        if not isinstance(n, dict):
            j.fail(nw, f"expected an object, got {type(n).__name__}")
        matrix = None
        if n.get("matrix") is not None:
            m = _vec(j, n, "matrix", 16, np.eye(4).ravel(), nw).reshape(4, 4).T  # column-major in the file
            if not np.allclose(m, np.eye(4)):
                matrix = m
        mesh = j.int(n, "mesh", nw)
        targets = 0
        if mesh is not None and mesh < len(meshes) and isinstance(meshes[mesh], dict):
            prims = j.list(meshes[mesh], "primitives", f"/meshes/{mesh}")
            for pi, p in enumerate(prims):
                if isinstance(p, dict):
                    targets = max(targets, len(j.list(p, "targets", f"/meshes/{mesh}/primitives/{pi}")))
        children = j.list(n, "children", nw)
        for ci, c in enumerate(children):
            if isinstance(c, bool) or not isinstance(c, int):
                j.fail(f"{nw}/children/{ci}", f"expected a node index, got {c!r}")
        name = j.str(n, "name", nw, "") or ""
        nodes.append(Node(
            index=i, name=name, children=list(children),
            translation=_vec(j, n, "translation", 3, [0, 0, 0], nw),
            rotation=_vec(j, n, "rotation", 4, [0, 0, 0, 1], nw),
            scale=_vec(j, n, "scale", 3, [1, 1, 1], nw),
            matrix=matrix, mesh=mesh, skin=j.int(n, "skin", nw), morph_targets=targets,
        ))
    for node in nodes:
        for ci, c in enumerate(node.children):
            if not 0 <= c < len(nodes):
                j.fail(f"/nodes/{node.index}/children/{ci}", f"node {c} does not exist ({len(nodes)} nodes)")
            if nodes[c].parent is not None and nodes[c].parent != node.index:
                j.fail(f"/nodes/{node.index}/children/{ci}", f"node {c} already has parent {nodes[c].parent}")
            nodes[c].parent = node.index
    _refuse_loops(j, nodes)
    return nodes


def _refuse_loops(j: JsonView, nodes: list[Node]) -> None:
    """The hierarchy must be a forest (the validator's NODE_LOOP): every parent chain ends."""
    state = [0] * len(nodes)  # 0 unseen, 1 on the current chain, 2 known to end
    for start in range(len(nodes)):
        chain, i = [], start
        while i is not None and state[i] == 0:
            state[i] = 1
            chain.append(i)
            i = nodes[i].parent
        if i is not None and state[i] == 1:
            loop, k = [i], nodes[i].parent
            while k != i:
                loop.append(k)
                k = nodes[k].parent
            # Name the edge leaving the loop's smallest node: the same pointer whichever node started the walk.
            p = min(loop)
            child = next(c for c in nodes[p].children if c in loop)
            j.fail(f"/nodes/{p}/children/{nodes[p].children.index(child)}",
                   f"node {child} is its own ancestor (a loop in the hierarchy)")
        for k in chain:
            state[k] = 2


def _target(doc: GltfDocument, ch: dict, where: str):
    """(node, path, pointer) for a channel tweenkit resamples, or (None, target, reason)."""
    j = doc.json
    t = ch.get("target")
    if not isinstance(t, dict):
        j.fail(where + "/target", "channel has no target object")
    path = t.get("path")
    if path == "pointer":
        exts = t.get("extensions") if isinstance(t.get("extensions"), dict) else {}
        ext = exts.get("KHR_animation_pointer") if isinstance(exts.get("KHR_animation_pointer"), dict) else {}
        pointer = ext.get("pointer")
        if not isinstance(pointer, str):
            j.fail(where + "/target/extensions/KHR_animation_pointer", "pointer channel without a pointer string")
        m = NODE_POINTER.match(pointer)
        if m is None:
            return None, pointer, "KHR_animation_pointer target other than a node transform or weights"
        return int(m.group(1)), m.group(2), pointer
    if path not in ("rotation", "translation", "scale", "weights"):
        return None, str(path), f"unknown target path {path!r}"
    node = t.get("node")
    if node is None:
        return None, str(path), "channel target has no node"
    if isinstance(node, bool) or not isinstance(node, int):
        j.fail(where + "/target/node", f"expected a node index, got {node!r}")
    return node, path, None


class _Spec(NamedTuple):
    """One channel to read: where it is, what it targets, and its sampler's parts."""

    anim: int
    channel: int
    where: str
    node: int
    path: str
    pointer: str | None
    sampler: int
    interp: str
    inp: int
    outp: int

    @property
    def sw(self) -> str:
        return f"/animations/{self.anim}/samplers/{self.sampler}"


def _spec(doc: GltfDocument, ai: int, ci: int, ch: dict, node: int, path: str, pointer, samplers: list) -> _Spec:
    j = doc.json
    where = f"/animations/{ai}/channels/{ci}"
    si = ch.get("sampler")
    if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
        j.fail(where + "/sampler", f"sampler {si!r} does not exist ({len(samplers)} samplers)")
    sw = f"/animations/{ai}/samplers/{si}"
    s = samplers[si]
    if not isinstance(s, dict):
        j.fail(sw, f"expected an object, got {type(s).__name__}")
    interp = s.get("interpolation", "LINEAR")
    if interp not in INTERPOLATIONS:
        j.fail(sw + "/interpolation", f"unknown interpolation {interp!r}")
    for key in ("input", "output"):
        v = s.get(key)
        if isinstance(v, bool) or not isinstance(v, int):
            j.fail(f"{sw}/{key}", f"expected an accessor index, got {v!r}"[:200])
    return _Spec(ai, ci, where, node, path, pointer, si, interp, s.get("input"), s.get("output"))


#: Target paths a channel names directly (no KHR_animation_pointer).
_NODE_PATHS = ("rotation", "translation", "scale", "weights")


def _clean_samplers(samplers: list) -> list[tuple | None]:
    """Per sampler, (interpolation, input, output) when :func:`_spec` raises nothing for it, else None."""
    return [p if type(s) is dict and (p := (s.get("interpolation", "LINEAR"), s.get("input"), s.get("output")))[0]
            in INTERPOLATIONS and type(p[1]) is int and type(p[2]) is int else None for s in samplers]


def _animations(doc: GltfDocument, n_nodes: int) -> tuple[list[Animation], list[tuple]]:
    """Animations (pass-through channels filled in) and the channels to read, in file order,
    as :class:`_Spec` fields (plain tuples on the common path).

    The common channel (a node's TRS or weights through a well-formed sampler) is
    recognised with a few dict lookups, the samplers checked once per animation;
    every other channel takes the full per-channel checks, so the first problem
    found is the one the file order gives.
    """
    j = doc.json
    animations, specs = [], []
    for ai, anim in enumerate(j.list(doc.raw, "animations", "")):
        aw = f"/animations/{ai}"
        if not isinstance(anim, dict):
            j.fail(aw, f"expected an object, got {type(anim).__name__}")
        result = Animation(name=j.str(anim, "name", aw, "") or "", index=ai)
        samplers = j.list(anim, "samplers", aw)
        clean, n_samplers = _clean_samplers(samplers), len(samplers)
        for ci, ch in enumerate(j.list(anim, "channels", aw)):
            where = f"{aw}/channels/{ci}"
            t = ch.get("target") if type(ch) is dict else None
            if type(t) is dict:
                node, path, si = t.get("node"), t.get("path"), ch.get("sampler")
                if type(node) is int and 0 <= node < n_nodes and path in _NODE_PATHS \
                        and type(si) is int and 0 <= si < n_samplers and clean[si] is not None:
                    specs.append((ai, ci, where, node, path, None, si, *clean[si]))
                    continue
            if not isinstance(ch, dict):
                j.fail(where, f"expected an object, got {type(ch).__name__}")
            node, path_or_target, pointer_or_reason = _target(doc, ch, where)
            if node is None:
                si = ch.get("sampler")
                if isinstance(si, bool) or not isinstance(si, int) or not 0 <= si < len(samplers):
                    j.fail(where + "/sampler", f"sampler {si!r} does not exist ({len(samplers)} samplers)")
                result.passthrough.append(PassThrough(where, path_or_target, pointer_or_reason,
                                                      source={"channel": ci, "sampler": ch.get("sampler")}))
                continue
            if not 0 <= node < n_nodes:
                j.fail(where + "/target/node", f"node {node} does not exist")
            specs.append(_spec(doc, ai, ci, ch, node, path_or_target, pointer_or_reason, samplers))
        animations.append(result)
    return animations, specs


def _buffer_of(doc: GltfDocument):
    """``doc.buffer`` with its cache looked at first (the loader asks per accessor)."""
    cache = doc._buffers
    return lambda b: cache[b] if b in cache else doc.buffer(b)


def _input_times(doc: GltfDocument, order: list[int]) -> list[np.ndarray] | None:
    """Stored times (float32, 1-D) of the input accessors ``order`` when each is a plain
    packed FLOAT SCALAR inside its buffer; None otherwise, and when a buffer fails to
    load (the checked path then reports the first problem in channel order)."""
    lay = doc.layout
    try:
        return lay.raws(order, _buffer_of(doc), flat=True, require=lay.times_a)
    except InputError:
        return None


def _checked_times(doc: GltfDocument, specs: list[tuple]) -> dict[int, np.ndarray]:
    """Input accessors decoded one at a time in channel order, each checked SCALAR."""
    j = doc.json
    times: dict[int, np.ndarray] = {}
    for sp in map(_Spec._make, specs):
        if sp.inp not in times:
            a = doc.accessor(sp.inp, where=sp.sw + "/input")
            if a.shape[1] != 1:
                j.fail(f"/accessors/{sp.inp}", "animation input must be SCALAR")
            times[sp.inp] = a[:, 0]
    return times


def _check_inputs(doc: GltfDocument, specs: list[tuple]) -> tuple[dict[int, np.ndarray], dict[int, tuple]]:
    """Decode every input accessor once and check them all together:
    SCALAR, finite, never decreasing (one vectorized pass over the concatenation); with
    the inputs that hold equal neighbouring times, untied (:func:`_untied`).

    The times of all inputs live in one read-only float64 array; each input's times
    are a view of it, the same object for every channel that shares the input."""
    j = doc.json
    keys = list(dict.fromkeys(sp[8] for sp in specs))
    if not keys:
        return {}, {}
    parts = None if doc.few_accessors() else _input_times(doc, keys)
    if parts is None:
        parts = list(_checked_times(doc, specs).values())  # same order: first use
    cat = np.concatenate(parts, dtype=np.float64)
    cat.setflags(write=False)
    ends = np.cumsum([len(p) for p in parts])
    bounds = ends.tolist()
    times = dict(zip(keys, map(cat.__getitem__, map(slice, [0] + bounds[:-1], bounds))))
    if not np.isfinite(cat).all():
        bad = int(np.searchsorted(ends, int(np.argmax(~np.isfinite(cat))), side="right"))
        j.fail(f"/accessors/{keys[bad]}", "animation input holds NaN or infinite times")
    # t[k+1] < t[k] is the same test as diff < 0 for finite floats, without the float64 diff.
    steps_bad = cat[1:] < cat[:-1]
    steps_bad[ends[:-1] - 1] = False  # the jump from one accessor to the next is not a step
    if steps_bad.any():
        pos = int(np.argmax(steps_bad))
        acc = int(np.searchsorted(ends, pos, side="right"))
        t = times[keys[acc]]
        k = pos + 1 - (ends[acc - 1] if acc else 0)
        j.fail(f"/accessors/{keys[acc]}",
               f"animation input times must increase strictly (key {k}: {t[k]:g} after {t[k - 1]:g})")
    # Equal times (a jump written as two keys at one time) are read as players read them:
    # tracks get untied times (repair.untie); the rules still see the stored ones.
    ties = cat[1:] == cat[:-1]
    ties[ends[:-1] - 1] = False
    tied = set()
    if ties.any():
        tied = {keys[i] for i in np.unique(np.searchsorted(ends, np.flatnonzero(ties), side="right")).tolist()}
    doc._times.update((k, t) for k, t in times.items() if k not in tied)
    return times, {k: _untied(times[k]) for k in tied}


def _untied(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, int]:
    """(times, kept keys, jumps) of an input with equal neighbouring times."""
    from tweenkit.operations.repair import untie  # the one repair of duplicate times

    new, keep, jumps = untie(t)
    new.setflags(write=False)
    return new, keep, jumps


def _outputs(doc: GltfDocument, sp: _Spec, times: np.ndarray, node: Node):
    """Values (keys, per_key, width) of one channel's output, with format and count checks."""
    j = doc.json
    out = doc.accessor(sp.outp, where=sp.sw + "/output", float32=True)
    ow = f"/accessors/{sp.outp}"
    acc = doc.raw["accessors"][sp.outp]
    want_type, formats = A.OUTPUT_FORMATS[sp.path]
    ctype, normalized = acc.get("componentType"), bool(acc.get("normalized", False))
    if acc.get("type") != want_type or (ctype, normalized) not in formats:
        j.fail(ow, f"invalid output format for {sp.path}: {acc.get('type')} "
                   f"{A.COMPONENT_NAME.get(ctype, ctype)}{' normalized' if normalized else ''}")
    keys = len(times)
    per_key = 3 if sp.interp == "CUBICSPLINE" else 1
    if sp.interp == "CUBICSPLINE" and keys < 2:
        j.fail(sp.sw, "CUBICSPLINE needs at least 2 keys")
    if sp.path == "weights":
        total = out.shape[0]
        if total % (keys * per_key):
            j.fail(ow, f"{total} weights do not divide into {keys} keys"
                       f"{' × 3 (CUBICSPLINE)' if per_key == 3 else ''}")
        width = total // (keys * per_key)
        if node.morph_targets and width != node.morph_targets:
            j.fail(ow, f"{width} weights per key, but node {node.index} has {node.morph_targets} morph targets")
        return out.reshape(keys, per_key, width), ctype, normalized
    if out.shape[0] != keys * per_key:
        j.fail(ow, f"output has {out.shape[0]} elements, expected {keys * per_key} for {keys} {sp.interp} keys")
    return out.reshape(keys, per_key, out.shape[1]), ctype, normalized


def _checked_outputs(doc: GltfDocument, specs: list[tuple], times: dict, nodes: list[Node]) -> tuple[list, list, list]:
    """:func:`_outputs` channel by channel, raising the first problem in order; the
    values, componentTypes and normalized flags as :func:`_output_values` gives them."""
    values, ctypes, normalized = [], [], []
    for sp in map(_Spec._make, specs):
        v, ctype, norm = _outputs(doc, sp, times[sp.inp], nodes[sp.node])
        values.append(v if sp.interp == "CUBICSPLINE" else v[:, 0])
        ctypes.append(ctype)
        normalized.append(norm)
    return values, ctypes, normalized


def _decoded_outputs(doc: GltfDocument, order: list[int]) -> dict[int, np.ndarray] | None:
    """Output accessors ``order`` as accessor(float32=True) returns them (and cached
    there), or None when any fails to decode (the checked path reports it in order)."""
    lay = doc.layout
    try:
        raws = lay.raws(order, _buffer_of(doc))
        if raws is None:  # something unusual (sparse, strided, no data...): one at a time
            return {o: doc.accessor(o, float32=True) for o in order}
    except InputError:
        return None
    if lay.float_a[order].all():  # stored float32 is what accessor(float32=True) gives
        outs = dict(zip(order, raws))
    else:
        outs = {}
        for o, raw in zip(order, raws):
            if lay.ctype[o] != A.FLOAT:  # normalized integers, widened to float64
                raw = lay.finish(o, raw, True)
                if raw is None:
                    return None
                raw.setflags(write=False)
            outs[o] = raw
    doc._accessors.update(zip(zip(order, repeat(True)), outs.values()))
    return outs


#: Target path -> code, and per code whether (type code, componentType - 5120, normalized)
#: is an allowed animation output (the core spec's table, A.OUTPUT_FORMATS).
_PATH_CODE = {path: i for i, path in enumerate(_NODE_PATHS)}
_OUTPUT_OK = np.zeros((len(_NODE_PATHS), len(A.TYPE_CODE) + 1, 8, 2), dtype=bool)
for _path, (_type, _formats) in A.OUTPUT_FORMATS.items():
    for _ctype, _normalized in _formats:
        _OUTPUT_OK[_PATH_CODE[_path], A.TYPE_CODE[_type], _ctype - 5120, int(_normalized)] = True


def _output_values(doc: GltfDocument, specs: list[tuple], nodes: list[Node]) -> tuple[list, list, list] | None:
    """Per channel lists of values, componentType and normalized: values ``(keys, width)`` for
    STEP/LINEAR, ``(keys, 3, width)`` (in-tangent, value, out-tangent) for CUBICSPLINE.
    Decoded and checked (format, counts) for all channels in one vectorized pass; None
    when anything fails (:func:`_checked_outputs` then reports the first problem in order)."""
    order = list(dict.fromkeys(sp[9] for sp in specs))
    outs = _decoded_outputs(doc, order)
    if outs is None:
        return None
    lay = doc.layout
    cols = list(zip(*specs))
    path = np.fromiter(map(_PATH_CODE.__getitem__, cols[4]), dtype=np.int64, count=len(specs))
    cubic = np.array([i == "CUBICSPLINE" for i in cols[7]], dtype=bool)
    inp, outp = np.array(cols[8], dtype=np.int64), np.array(cols[9], dtype=np.int64)
    ctype = lay.ctype_a[outp]
    if not _OUTPUT_OK[path, lay.type_code_a[outp], ctype - 5120, lay.normalized_a[outp].astype(np.int64)].all():
        return None
    keys, total = lay.count_a[inp], lay.count_a[outp]  # decoded arrays have count rows
    span = np.where(cubic, 3, 1) * keys
    weights = path == _PATH_CODE["weights"]
    if (cubic & (keys < 2)).any() or (~weights & (total != span)).any():
        return None
    if weights.any():
        morph = np.array([nodes[n].morph_targets for n in cols[3]], dtype=np.int64)
        width = total // span
        if ((total % span != 0) | (morph != 0) & (width != morph))[weights].any():
            return None
    ctypes = list(map(lay.ctype.__getitem__, cols[9]))
    normalized = list(map(lay.normalized.__getitem__, cols[9]))
    if not (cubic.any() or weights.any()):  # the usual file: each output as decoded
        if len(order) == len(specs) and keys.min() >= 2:
            return list(map(outs.__getitem__, cols[9])), ctypes, normalized
        values, seen = [], set()
        for o, k in zip(cols[9], keys.tolist()):
            a = outs[o]
            if k < 2 or o in seen:  # the view _outputs gives: its own object, strides made canonical
                a = a.reshape(k, 1, a.shape[1])[:, 0]
            seen.add(o)
            values.append(a)
        return values, ctypes, normalized
    values = []
    for (_, _, _, _, p, _, _, interp, _, o), k in zip(specs, keys.tolist()):
        a = outs[o]
        per_key = 3 if interp == "CUBICSPLINE" else 1
        width = a.shape[0] // (k * per_key) if p == "weights" else a.shape[1]
        v = a.reshape(k, per_key, width)
        values.append(v if per_key == 3 else v[:, 0])
    return values, ctypes, normalized


def _all_finite(arrays, batch: int = 1 << 18) -> bool:
    """Whether every value of every array is finite, checked ``batch`` values at a time
    (one numpy call per batch, not per array; batches small enough to stay in cache)."""
    group, size = [], 0
    for a in arrays:
        group.append(a.reshape(-1))
        size += a.size
        if size >= batch:
            if not np.isfinite(group[0] if len(group) == 1 else np.concatenate(group)).all():
                return False
            group, size = [], 0
    return not group or bool(np.isfinite(np.concatenate(group)).all())


def _segment_max(values: np.ndarray, lengths: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """For consecutive segments of ``values`` (lengths ≥ 1, no NaN): each one's maximum
    and the index within the segment of its first occurrence (argmax per segment)."""
    if min(lengths) == max(lengths):  # equal lengths: a 2-D argmax
        rows = values.reshape(len(lengths), lengths[0])
        at = rows.argmax(axis=1)
        return rows[np.arange(len(lengths)), at], at
    ends = np.cumsum(lengths)
    starts = ends - lengths
    top = np.maximum.reduceat(values, starts)
    hit = values == np.repeat(top, lengths)
    first = np.minimum.reduceat(np.where(hit, np.arange(len(values)), len(values)), starts)
    return top, first - starts


#: Rotation keys per batch of the norm computation (1 MiB of float32 quaternions).
_NORM_BATCH = 1 << 16


def _rotation_norms(key_values: list[np.ndarray]):
    """Norm statistics of rotation keys ``key_values`` (one ``(K, 4)`` array per channel).

    Returns (all norms finite, [(max |norm - 1|, its key)] per channel, {channel: norms}
    for the channels whose norms are needed later: a zero-length key or one off unit
    beyond :data:`UNIT_SLACK`). Norms are float64 copies of the float32 (or, when any
    channel's keys are float64, float64) norms of the keys as stored, computed exactly
    as ``np.sqrt(np.einsum("ij,ij->i", q, q))`` over the concatenation: einsum sums each
    row on its own, so the same holds a batch of channels at a time (about
    :data:`_NORM_BATCH` keys, so the temporaries stay small)."""
    dtype = np.result_type(*{v.dtype for v in key_values})
    lengths = list(map(len, key_values))
    ends = np.cumsum(lengths)
    # A batch: the channels whose last key falls in the same block of _NORM_BATCH keys.
    block = (ends - 1) // _NORM_BATCH
    cuts = [0] + (np.flatnonzero(block[1:] != block[:-1]) + 1).tolist() + [len(key_values)]
    finite, stats, kept = True, [], {}
    for first, stop in zip(cuts[:-1], cuts[1:]):
        group, sizes = key_values[first:stop], lengths[first:stop]
        cat = np.concatenate(group, dtype=dtype)
        squares = np.einsum("ij,ij->i", cat, cat)
        norms = np.sqrt(squares, out=squares).astype(np.float64)
        dev = np.subtract(norms, 1.0)
        top, at = _segment_max(np.abs(dev, out=dev), sizes)
        finite = finite and bool(np.isfinite(top).all())  # a NaN or infinite norm tops its channel
        stats.extend(zip(top.tolist(), at.tolist()))
        offsets = [0, *np.cumsum(sizes).tolist()]
        zero = np.logical_or.reduceat(norms < Q.ZERO_NORM, offsets[:-1])
        for k in np.flatnonzero(zero | (top > UNIT_SLACK)).tolist():
            kept[first + k] = norms[offsets[k]:offsets[k + 1]]
    return finite, stats, kept


#: Value dtypes a :class:`Track` keeps as they are.
_TRACK_DTYPES = (np.dtype(np.float32), np.dtype(np.float64))


def _channels(doc: GltfDocument, specs: list[tuple], nodes: list[Node], animations: list[Animation]) -> None:
    """A track and a channel for every channel ``specs`` names, added to ``animations``
    (and the tracks to ``doc.original_tracks``); the numeric checks run once over all
    data, not per channel."""
    j = doc.json
    if not specs:
        return
    times, untied = _check_inputs(doc, specs)
    values, ctypes, normalized = (None if doc.few_accessors() else _output_values(doc, specs, nodes)) \
        or _checked_outputs(doc, specs, times, nodes)
    if untied:
        values = [v[untied[sp[8]][1]] if sp[8] in untied else v for sp, v in zip(specs, values)]
        times = {**times, **{k: u[0] for k, u in untied.items()}}
    # Rotation keys (LINEAR/STEP: the values; CUBICSPLINE: the spline vertices) in one pass.
    rot = [i for i, sp in enumerate(specs) if sp[4] == "rotation"]
    finite, stats, kept = _rotation_norms(
        [values[i][:, 1] if specs[i][7] == "CUBICSPLINE" else values[i] for i in rot]) if rot else (True, [], {})
    # Every output value must be finite. Finite norms vouch for LINEAR/STEP rotation outputs;
    # the others are checked directly. On any doubt, the per-output check names the first.
    covered = {specs[i][9] for i in rot if specs[i][7] != "CUBICSPLINE"} if finite else set()
    first_use = {}
    for sp, v in zip(specs, values):
        if sp[9] not in covered:
            first_use.setdefault(sp[9], v)
    if not _all_finite(first_use.values()):
        seen: set[int] = set()
        for sp, v in zip(specs, values):
            if sp[9] not in seen:
                seen.add(sp[9])
                if not np.all(np.isfinite(v)):
                    j.fail(f"/accessors/{sp[9]}", "animation output holds NaN or infinite values")
    errors = [None] * len(specs)  # (max |norm - 1|, its key) of rotation channels
    unit_error = doc.unit_error
    for i, e in zip(rot, stats):
        errors[i] = e
        if specs[i][7] != "CUBICSPLINE":  # its values are every stored row of the output
            unit_error[specs[i][9]] = e[0]
    norms_of = [None] * len(specs)  # the norms of channels that need them below
    for k, norms in kept.items():
        norms_of[rot[k]] = norms
    accessors = doc.raw.get("accessors")
    bounds = {k: "min" in accessors[k] and "max" in accessors[k] for k in times}
    original = doc.original_tracks
    trusted, ndarray = Track.trusted, np.ndarray
    for (ai, ci, where, node, path, pointer, si, interp, inp, outp), v, ctype, norm, error, norms in zip(
            specs, values, ctypes, normalized, errors, norms_of):
        meta = {"input": inp, "output": outp, "output_type": ctype, "normalized": norm,
                "sampler": si, "input_has_bounds": bounds[inp]}
        if inp in untied:
            meta["ties"] = untied[inp][2]
        if error is not None:
            meta["max_norm_error"], meta["max_norm_error_key"] = error
        t = times[inp]
        if interp == "CUBICSPLINE":
            track = Track(t, v[:, 1], interp, error is not None, v[:, 0], v[:, 2], meta=meta)
        else:
            if norms is not None:
                if np.any(norms < Q.ZERO_NORM):
                    j.fail(f"/accessors/{outp}",
                           f"rotation key {int(np.argmax(norms < Q.ZERO_NORM))} is a zero-length quaternion")
                # Normalizing never changes a rotation; only keys off unit beyond float32
                # rounding need it (and a copy) for component-wise blends to stay unit.
                if meta["max_norm_error"] > UNIT_SLACK:
                    v = (v / norms[:, None]).astype(v.dtype)
            # The times are 1-D float64 views; values already in the constructor's final form
            # (2-D float32 or float64, one row per key) skip its checks and conversions.
            if type(v) is ndarray and v.ndim == 2 and v.dtype in _TRACK_DTYPES and 0 < len(v) == len(t):
                track = trusted(t, v, interp, error is not None, meta)
            else:
                track = Track(t, v, interp, error is not None, meta=meta)
        original[(ai, ci)] = track
        animations[ai].channels.append(Channel(node, path, track, where, pointer, {"channel": ci, "sampler": si}))


def _skins(doc: GltfDocument) -> list[Skin]:
    j = doc.json
    skins = []
    for i, sk in enumerate(j.list(doc.raw, "skins", "")):
        sw = f"/skins/{i}"
        if not isinstance(sk, dict):
            j.fail(sw, f"expected an object, got {type(sk).__name__}")
        joints = j.list(sk, "joints", sw)
        n_nodes = len(j.list(doc.raw, "nodes", ""))
        for ji, jn in enumerate(joints):
            if isinstance(jn, bool) or not isinstance(jn, int) or not 0 <= jn < n_nodes:
                j.fail(f"{sw}/joints/{ji}", f"expected a node index below {n_nodes}, got {jn!r}")
        ibm_index = sk.get("inverseBindMatrices")
        if ibm_index is not None:
            ibm = doc.accessor(ibm_index, where=sw + "/inverseBindMatrices")
            if ibm.shape != (len(joints), 16):
                j.fail(sw + "/inverseBindMatrices", f"expected {len(joints)} MAT4 matrices, got {ibm.shape[0]}")
            ibm = ibm.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major in the file
        else:
            ibm = np.broadcast_to(np.eye(4), (len(joints), 4, 4)).copy()
        skins.append(Skin(index=i, joints=list(joints), inverse_bind=ibm))
    return skins


def read(path, *, uri_root=None) -> Scene:
    """Read a ``.gltf`` or ``.glb`` into a :class:`Scene` with ``document`` set
    (``uri_root``: see :func:`load_document`)."""
    with gc_paused():
        return _scene(load_document(path, uri_root=uri_root))


def read_gltf2(gltf, *, base_dir=None, uri_root=None) -> Scene:
    """Read a ``pygltflib.GLTF2`` into a :class:`Scene` (arguments: see :func:`load_gltf2`)."""
    with gc_paused():
        return _scene(load_gltf2(gltf, base_dir=base_dir, uri_root=uri_root))


def _scene(doc: GltfDocument) -> Scene:
    nodes = _nodes(doc)
    default_roots(doc.path, doc.raw, listing=False)   # a scene that references nothing: refused
    animations, specs = _animations(doc, len(nodes))
    _channels(doc, specs, nodes, animations)
    return Scene(path=doc.path, format="gltf", nodes=nodes, animations=animations, document=doc,
                 skins=_skins(doc))


@contextmanager
def gc_paused():
    """Hold off the cyclic garbage collector while a file is read (or checked).

    Reading builds acyclic containers by the ten thousand (the JSON tree, then a
    track, a channel and their dicts per channel). The collector runs every 700
    new containers and, as they survive, walks the whole growing heap again: a
    quarter of the load time of a 10,000-channel file, with nothing to free.
    Nothing read here forms a cycle, so pausing it loses nothing; what a caller
    does inside may, and is collected once the pause ends. Nests."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()
