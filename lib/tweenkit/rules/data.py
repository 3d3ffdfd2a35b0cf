"""Per-file columnar data the rules share (:mod:`tweenkit.rules`).

The rules read the same arrays over and over: every channel's
"key equals the previous key" mask, whether the track is constant, its median
key spacing, the dot products of adjacent rotation keys. Computed per rule
and per channel, that is thousands of tiny numpy calls per file; here each
is computed once per file, over all tracks at once (tracks concatenated, one
vectorized pass, per-track results cut out by segment offsets).

Two kinds of result:

* **Exact** columns (``same``, ``constant``, the spacing statistics) are the
  very arithmetic the per-track definitions do, elementwise on the same
  dtypes, so a rule can use them in place of its own computation.
* **Screens** (``hemisphere_suspect``, ``through_zero_suspect``) are
  conservative: a track they clear cannot give a finding, a track they flag
  is re-checked by the rule's own per-track code (which computes in the
  track's stored dtype and writes the message). A screen costs one pass over
  all keys; the re-check costs only the few flagged tracks.
"""
from __future__ import annotations

import operator
from itertools import repeat

import numpy as np

from tweenkit.errors import InputError
from tweenkit.io.gltf.accessors import MAX_DECODED_BYTES, OUTPUT_FORMATS, TYPE_WIDTH
from tweenkit.maths import quat as Q
from tweenkit.model.arrays import median, sorted_unique

#: Two keys are duplicates when every component differs by at most this
#: (rotations compared up to sign). Same value as ``rules.DUPLICATE_TOLERANCE``.
DUPLICATE_TOLERANCE = 1e-6
#: Linear rotation intervals whose keys' dot product falls below this pass
#: within ``rules.ZERO_PATH_TOLERANCE`` (1e-2) of zero: ``sqrt((1 + d) / 2) < 1e-2``.
THROUGH_ZERO_DOT = -0.9998
#: Screen margin, relative to ``|a|² + |b|²`` of the two keys: far above the
#: rounding error of a float32 four-term dot product (~1e-7 relative).
SCREEN_MARGIN = 1e-5
#: Keys larger than this (or non-finite) skip the screens: their float32 products may overflow.
SCREEN_MAX_ABS = 1e9


def same_as_previous_reference(track) -> np.ndarray:
    """``(K-1,)`` bool: key k equals key k-1 within :data:`DUPLICATE_TOLERANCE`
    (rotations up to sign, after hemisphere continuity; CUBICSPLINE: both
    tangents of both keys are zero too). The per-track definition; the
    columns compute the same thing for all non-cubic tracks at once."""

    v = Q.unflip(track.values) if track.rotation and len(track.values) >= 2 else track.values
    same = np.all(np.abs(np.diff(v, axis=0)) <= DUPLICATE_TOLERANCE, axis=1)
    if track.interpolation == "CUBICSPLINE":
        for tan in (track.in_tangents, track.out_tangents):
            same &= np.all(np.abs(tan[1:]) <= DUPLICATE_TOLERANCE, axis=1) & \
                np.all(np.abs(tan[:-1]) <= DUPLICATE_TOLERANCE, axis=1)
    return same


def _segment_starts(lengths: np.ndarray) -> np.ndarray:
    return np.concatenate([[0], np.cumsum(lengths)[:-1]]).astype(np.int64)


class TrackColumns:
    """Shared per-track data of a scene's tracks (in rule iteration order).

    ``keys`` (int per track), ``constant`` (bool: ≥ 2 keys, all equal),
    ``any_same`` (bool: some key equals its predecessor), ``median_dt``
    (seconds: median key spacing, NaN below 2 keys), ``max_dt`` (seconds:
    largest spacing), the rotation screens (``screened``,
    ``hemisphere_suspect``, ``through_zero_suspect``: a screened track that
    is not a suspect has no such finding) and :meth:`same` (the per-track
    mask, a view into one concatenated array).
    """

    def __init__(self, tracks: list):
        self.tracks = tracks
        n = len(tracks)
        self.keys = np.fromiter((len(t.times) for t in tracks), dtype=np.int64, count=n)
        self._same: list = [None] * n   # per track, or None: a slice of a group's mask (see same)
        self._groups: list = []         # per group, its concatenated mask
        self._group_of = np.zeros(n, dtype=np.int64)
        self._offset = np.zeros(n, dtype=np.int64)
        self.constant = np.zeros(n, dtype=bool)
        self.any_same = np.zeros(n, dtype=bool)
        self.hemisphere_suspect = np.zeros(n, dtype=bool)
        self.through_zero_suspect = np.zeros(n, dtype=bool)
        #: The rotation screens were computed for the track (non-cubic, ≥ 2 keys, width 4).
        self.screened = np.zeros(n, dtype=bool)
        groups: dict = {}
        for i, t, k in zip(range(n), tracks, self.keys.tolist()):
            if k < 2:
                self._same[i] = np.zeros(0, dtype=bool)
            elif t.interpolation == "CUBICSPLINE":
                self._cubic(i, t)
            else:
                # One group per stored dtype and width: the comparisons run in the stored dtype.
                v = t.values
                groups.setdefault((v.dtype.str, v.shape[1], bool(t.rotation)), []).append(i)
        # Non-finite or huge keys overflow the products; the library reports data, it does not warn.
        with np.errstate(over="ignore", invalid="ignore"):
            for (_, _, rotation), idx in groups.items():
                self._group(np.array(idx, dtype=np.int64), rotation)
        self._spacing(tracks)

    # key equality

    def same(self, i: int) -> np.ndarray:
        """``(K-1,)`` bool of track ``i``: key k equals key k-1 (read-only use)."""
        same = self._same[i]
        if same is None:   # cut out on demand: the rules ask for a few tracks only
            at = int(self._offset[i])
            same = self._groups[int(self._group_of[i])][at:at + int(self.keys[i]) - 1]
        return same

    def _cubic(self, i: int, t) -> None:
        """CUBICSPLINE tracks (rare): the per-track definition; not screened."""
        same = same_as_previous_reference(t)
        self._same[i] = same
        self.constant[i] = bool(np.all(same))
        self.any_same[i] = bool(np.any(same))

    def _group(self, idx: np.ndarray, rotation: bool) -> None:
        """Same-as-previous masks of tracks ``idx`` (≥ 2 keys, one dtype and width), in one pass."""
        keys = self.keys[idx]
        starts = _segment_starts(keys)
        offsets = _segment_starts(keys - 1)  # of each track's pairs, once the joins are dropped
        v = np.concatenate([self.tracks[i].values for i in idx])
        # Steps from one track's last key to the next track's first key belong to no track.
        inner = np.ones(len(v) - 1, dtype=bool)
        inner[starts[1:] - 1] = False
        if rotation:
            q = np.asarray(v, dtype=np.float64)
            dots = np.sum(q[1:] * q[:-1], axis=-1)  # exactly quat.unflip's dot products
            v = self._unflip(q, dots, keys, starts, inner)
            if q.shape[1] == 4:
                self._screens(idx, q, dots, inner, offsets)
        same = np.all(np.abs(np.diff(v, axis=0)) <= DUPLICATE_TOLERANCE, axis=1)[inner]
        self._group_of[idx] = len(self._groups)
        self._offset[idx] = offsets
        self._groups.append(same)
        bounds = np.append(offsets, len(same))
        self.constant[idx] = ~segment_any(~same, bounds)
        self.any_same[idx] = segment_any(same, bounds)

    @staticmethod
    def _unflip(q, dots, keys, starts, inner) -> np.ndarray:
        """Hemisphere continuity per track (:func:`tweenkit.maths.quat.unflip` on each, float64):
        key k's sign is the parity of the negative dot products since the track's first key."""
        parity = np.concatenate([[0], np.cumsum((dots < 0) & inner)])
        flips = (parity - np.repeat(parity[starts], keys)) % 2
        return q * np.where(flips == 1, -1.0, 1.0)[:, None]

    def _screens(self, idx, q, dots, inner, offsets) -> None:
        """Flag rotation tracks where some adjacent raw keys may have dot < 0, or a LINEAR
        interval may pass through zero (dot < :data:`THROUGH_ZERO_DOT`), in the stored dtype.
        ``dots`` are float64; the margin covers float32 rounding, and keys that are huge or
        not finite flag their track outright (their float32 products may overflow)."""
        n2 = np.einsum("ij,ij->i", q, q)
        slack = SCREEN_MARGIN * (n2[1:] + n2[:-1])
        tame = np.all(np.abs(q) <= SCREEN_MAX_ABS, axis=1)  # False for NaN and inf too
        wild = ~(tame[1:] & tame[:-1])
        hemi = ((dots < slack) | wild)[inner]
        zero = ((dots < THROUGH_ZERO_DOT + slack) | wild)[inner]
        self.screened[idx] = True
        bounds = np.append(offsets, len(hemi))
        self.hemisphere_suspect[idx] = segment_any(hemi, bounds)
        self.through_zero_suspect[idx] = segment_any(zero, bounds)

    # key spacing

    def _spacing(self, tracks) -> None:
        """Median and largest key spacing, once per distinct times array (tracks that share a
        time accessor share the array object)."""
        index, unique = [], {}
        for t in tracks:
            j = unique.setdefault(id(t.times), (len(unique), t.times))[0]
            index.append(j)
        self.times_index = np.array(index, dtype=np.int64)
        self.unique_times = [arr for _, arr in sorted(unique.values(), key=lambda x: x[0])]
        med, top = _segment_spacing(self.unique_times)
        self.median_dt = med[self.times_index] if tracks else np.zeros(0)
        self.max_dt = top[self.times_index] if tracks else np.zeros(0)


def _segment_spacing(arrays: list) -> tuple[np.ndarray, np.ndarray]:
    """Median (:func:`tweenkit.model.arrays.median`) and largest key spacing of each array (NaN for
    one key), float64. Finite spacings: one diff and one sort over the concatenation (each
    array's spacings sorted within its segment; the middle ones averaged as ``median`` does);
    otherwise each array on its own."""
    n = len(arrays)
    med, top = np.full(n, np.nan), np.full(n, np.nan)
    if not n:
        return med, top
    lens = np.fromiter(map(len, arrays), dtype=np.int64, count=n)
    cat = np.concatenate(arrays, dtype=np.float64)
    dt = cat[1:] - cat[:-1]   # np.diff's arithmetic; the joins between arrays are dropped next
    inner = np.ones(len(dt), dtype=bool)
    inner[np.cumsum(lens)[:-1] - 1] = False
    dt = dt[inner]
    if not np.isfinite(dt).all():
        for j, times in enumerate(arrays):
            d = np.diff(times)
            if len(d):
                med[j], top[j] = median(d), float(np.max(d))
        return med, top
    m = lens - 1                       # spacings per array
    has = np.flatnonzero(m > 0)
    if not len(has):
        return med, top
    starts = _segment_starts(m)
    seg = np.repeat(np.arange(n), m)
    v = dt[np.lexsort((dt, seg))]      # by array, then by spacing
    top[has] = v[starts[has] + m[has] - 1]
    med[has] = v[starts[has] + m[has] // 2]
    even = has[m[has] % 2 == 0]
    mid = starts[even] + m[even] // 2
    med[even] = (v[mid - 1] + v[mid]) / 2
    return med, top


# ---------------------------------------------------------------------------------------------
# Document rules: columns over the raw glTF JSON and the accessors' stored floats

#: Index columns: -1 where a JSON value is not an index (not an int, a bool, negative);
#: :data:`HUGE` for an int index beyond any list (still an index, one that resolves to nothing).
HUGE = 1 << 62


#: Element ranges closer than this (float32 elements) are tested as one run, gap included:
#: one call over a few extra floats is cheaper than one call per accessor.
BRIDGE = 1 << 12


def _all_small_ints(values: list):
    """``values`` as int64 when every one is an int within ±:data:`HUGE` (the usual case,
    checked in C), else None."""
    if set(map(type, values)) <= {int}:
        try:
            out = np.array(values, dtype=np.int64)
        except OverflowError:  # a JSON integer beyond 64 bits
            return None
        if not len(out) or (out.max() < HUGE and out.min() > -HUGE):
            return out
    return None


def index_column(values: list) -> np.ndarray:
    """int64 column of JSON values read as indices (``rules.framework.as_index``): -1 for "not an
    index", :data:`HUGE` for ints too large for int64 arithmetic."""
    out = _all_small_ints(values)
    if out is None:
        return np.array([(v if v < HUGE else HUGE) if type(v) is int and v >= 0 else -1 for v in values],
                        dtype=np.int64)
    out[out < 0] = -1
    return out


def int_column(values: list, default: int = -1) -> np.ndarray:
    """int64 column of JSON ints within ±:data:`HUGE`; ``default`` for anything else."""
    out = _all_small_ints(values)
    if out is None:
        return np.array([v if type(v) is int and -HUGE < v < HUGE else default for v in values], dtype=np.int64)
    return out


def json_field(objects: list, key: str, default=None) -> list:
    """``[o.get(key, default) for o in objects]`` for a list of dicts (:func:`as_objects` makes
    one of any list), walked by ``map`` in C: every column of the document rules starts
    as one of these, one per JSON field, so a 10,000-accessor file costs no Python frame
    per accessor and field."""
    return list(map(dict.get, objects, repeat(key), repeat(default)))


def is_none(values: list) -> np.ndarray:
    """bool column: each value is None (JSON null or an absent field)."""
    return np.fromiter(map(operator.is_, values, repeat(None)), dtype=bool, count=len(values))


def equals(values: list, what) -> np.ndarray:
    """bool column: each value ``== what`` (``what`` a str: any other type compares False)."""
    return np.fromiter(map(operator.eq, values, repeat(what)), dtype=bool, count=len(values))


def has_key(objects: list, key: str) -> np.ndarray:
    """bool column: each dict of ``objects`` holds ``key`` (whatever its value, null too)."""
    return np.fromiter(map(operator.contains, objects, repeat(key)), dtype=bool, count=len(objects))


def code_column(values: list, codes: dict) -> np.ndarray:
    """int64 column of ``codes[value]`` for the str values ``codes`` names, -1 for anything else
    (another string, a number, a list: JSON values of any type)."""
    if set(map(type, values)) <= {str}:  # the usual case, looked up in C
        return np.fromiter(map(codes.get, values, repeat(-1)), dtype=np.int64, count=len(values))
    return np.array([codes.get(v, -1) if type(v) is str else -1 for v in values], dtype=np.int64)


def segment_any(mask: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Per segment ``[offsets[j], offsets[j+1])`` of ``mask``: some entry is True.
    (Positions and a binary search: much faster than ``np.logical_or.reduceat`` on
    bools when few entries are True, and empty segments come out False.)"""
    pos = np.flatnonzero(mask)
    return np.searchsorted(pos, offsets[1:]) > np.searchsorted(pos, offsets[:-1])


def as_objects(items: list) -> tuple[list, np.ndarray]:
    """``items`` with ``{}`` for anything not a JSON object, and which ones were objects."""
    if set(map(type, items)) <= {dict}:  # checked in C
        return items, np.ones(len(items), dtype=bool)
    return [o if isinstance(o, dict) else {} for o in items], np.array([isinstance(o, dict) for o in items],
                                                                       dtype=bool)


def take(column: np.ndarray, index: np.ndarray, fill) -> np.ndarray:
    """``column[index]``, with ``fill`` where ``index`` is outside ``[0, len(column))``."""
    ok = (index >= 0) & (index < len(column))
    if ok.all():  # every reference resolves (the usual case): one gather, a new array as below
        return column[index]
    out = np.full(len(index), fill, dtype=column.dtype)
    out[ok] = column[index[ok]]
    return out


#: Accessor type -> code in :attr:`AccessorColumns.type_code`, and each code's width.
_TYPE_CODE = {t: i for i, t in enumerate(TYPE_WIDTH)}
_TYPE_WIDTHS = np.array(list(TYPE_WIDTH.values()), dtype=np.int64)


class AccessorColumns:
    """Per accessor of a glTF (``raw["accessors"]``), for screening the document rules.

    ``exists`` (a JSON object), ``count`` (the JSON int, -1 when not a
    non-negative int), ``has_data`` (a bufferView or sparse), ``plain``
    (dict, int ``count >= 1``, known ``type``, no other surprise the rules
    report on), and ``fast``: the accessor is tightly packed FLOAT data with no
    sparse part that :func:`tweenkit.io.gltf.accessors.decode` reads without error
    as a float32 view of its buffer, starting on a 4-byte boundary. For those,
    ``buffer``, ``start`` (float32 elements into the buffer), ``width`` and
    ``size`` (float32 elements) locate the data, and :meth:`floats` returns it
    without decoding anything. Every other accessor is left to the rules'
    exact per-accessor path. Only accessors ``used`` (by animation samplers) can be
    fast: the buffers of the others are not read.
    """

    def __init__(self, doc, accessors: list, views: list, raw: dict, used: np.ndarray):

        n = len(accessors)
        self.n = n
        acc, self.exists = as_objects(accessors)
        self.count = index_column(json_field(acc, "count"))
        views_raw = json_field(acc, "bufferView")
        no_sparse = is_none(json_field(acc, "sparse"))
        self.has_data = (~is_none(views_raw) | ~no_sparse) & self.exists
        self.type_code = code_column(json_field(acc, "type"), _TYPE_CODE)   # -1: not a type glTF knows
        self.ctype = int_column(json_field(acc, "componentType"))
        self.normalized = np.fromiter(map(bool, json_field(acc, "normalized", False)), dtype=bool, count=n)
        self._output_ok: dict = {}
        self.width = np.append(_TYPE_WIDTHS, 0)[self.type_code]   # code -1: the appended 0
        floats = self.ctype == 5126
        # not SCALAR FLOAT: ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT (SCALAR is the one width-1 type)
        self.scalar_float = floats & (self.width == 1) & ~self.normalized
        self.bounds = has_key(acc, "min") & has_key(acc, "max")
        self.plain = self.exists & (self.count >= 1) & (self.count < HUGE) & (self.width > 0)

        # Where the float data is: the same checks decode() makes, column by column.
        view = index_column(views_raw)
        offset = int_column([a.get("byteOffset", 0) for a in acc])
        vd, v_ok = as_objects(views)
        # Per bufferView, shared with BUFFER_VIEW_TOO_LONG: buffer (index_column), byteOffset
        # (default 0) and byteLength (int_column: -1 where not an int).
        self.view_buffer = v_buffer = index_column(json_field(vd, "buffer"))
        self.view_offset = v_offset = int_column(json_field(vd, "byteOffset", 0))
        self.view_length = v_length = int_column(json_field(vd, "byteLength"))
        v_stride = int_column(json_field(vd, "byteStride", 0))
        v_has_stride = ~is_none(json_field(vd, "byteStride"))   # an explicit null: no stride either
        self.strided_view = take(v_has_stride & v_ok, view, False)  # ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE
        if not isinstance(raw.get("bufferViews", []), list):
            view = np.full(n, -1, dtype=np.int64)
        elem = 4 * self.width
        count = self.count
        start = take(v_offset, view, -1)
        length = take(v_length, view, -1)
        stride = take(v_stride, view, -1)
        self.buffer = take(v_buffer, view, -1)
        self.fast = (used & self.plain & floats & no_sparse & (view >= 0) & take(v_ok, view, False)
                     & (offset >= 0) & (start >= 0) & (length >= 1) & ((stride == 0) | (stride == elem))
                     & (count <= MAX_DECODED_BYTES // (8 * np.maximum(self.width, 1)))  # no overflow
                     & (offset + elem * count <= length) & ((start + offset) % 4 == 0) & (self.buffer >= 0))
        self.start = np.where(self.fast, (start + offset) // 4, 0)
        self.size = np.where(self.fast, count * self.width, 0)
        self._f32: dict = {}
        view_end = take(v_offset + v_length, view, HUGE)
        for b in sorted_unique(self.buffer[self.fast]).tolist():
            data = self._buffer(doc, b)
            on_b = self.fast & (self.buffer == b)
            # A buffer the reader cannot load, or a bufferView past its end: decode() raises.
            self.fast &= ~on_b | (view_end <= (len(data) if data is not None else -1))
            if data is not None:
                self._f32[b] = np.frombuffer(data, dtype="<f4", count=len(data) // 4)
        self.start[~self.fast] = 0
        self.size[~self.fast] = 0

    def output_ok(self, path: str) -> np.ndarray:
        """Per accessor: its type and (componentType, normalized) fit an output of ``path``
        (:data:`tweenkit.io.gltf.accessors.OUTPUT_FORMATS`)."""
        if path not in self._output_ok:
            want, formats = OUTPUT_FORMATS[path]
            ok = np.zeros(self.n, dtype=bool)
            for ct, norm in formats:
                ok |= (self.ctype == ct) & (self.normalized == norm)
            self._output_ok[path] = ok & (self.type_code == _TYPE_CODE[want])
        return self._output_ok[path]

    @staticmethod
    def _buffer(doc, b: int):
        """The bytes of buffer ``b``, or None when the reader cannot load it (the exact path
        reports why)."""

        try:
            return doc.buffer(b)
        except InputError:
            return None

    def nonfinite(self, index: np.ndarray) -> np.ndarray:
        """Per fast accessor of ``index``: some stored float is NaN or infinite.

        Reads the buffers in place: the accessors' element ranges are merged into runs
        (ranges that overlap, touch or lie within :data:`BRIDGE` floats of each other;
        usually a handful per file), each run is tested in one call, and the (rare) bad
        positions are mapped back to the accessors that hold them."""
        index = np.asarray(index, dtype=np.int64)
        out = np.zeros(len(index), dtype=bool)
        for b in sorted_unique(self.buffer[index]).tolist():
            on = np.flatnonzero(self.buffer[index] == b)
            start, end = self.start[index[on]], self.start[index[on]] + self.size[index[on]]
            order = np.argsort(start, kind="stable")
            s, e = start[order], np.maximum.accumulate(end[order])
            first = np.flatnonzero(np.concatenate([[True], s[1:] > e[:-1] + BRIDGE]))  # a run starts here
            last = np.concatenate([first[1:], [len(s)]]) - 1
            f32, bad = self._f32[b], []
            for rs, re_ in zip(s[first].tolist(), e[last].tolist()):
                run = f32[rs:re_]
                if not np.isfinite(run).all():
                    bad.append(np.flatnonzero(~np.isfinite(run)) + rs)
            if bad:
                pos = np.concatenate(bad)
                out[on] = np.searchsorted(pos, end) > np.searchsorted(pos, start)
        return out

    def chunks(self, index: np.ndarray, limit: int = 1 << 18):
        """:meth:`floats` of fast accessors ``index`` in consecutive groups of about ``limit``
        floats (an accessor is never split): ``(group, floats, offsets)`` per group. Groups keep
        the temporaries of a screen small (cache-sized) whatever the file's size."""
        index = np.asarray(index, dtype=np.int64)
        ends = np.cumsum(self.size[index])
        cut = np.searchsorted(ends, np.arange(limit, ends[-1] if len(ends) else 0, limit), side="left") + 1
        for group in np.split(index, sorted_unique(cut[cut < len(index)])):
            if len(group):
                yield (group,) + self.floats(group)

    def floats(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The stored float32 components of fast accessors ``index``, concatenated, and
        each accessor's offset into the result (``len(index) + 1`` entries)."""
        index = np.asarray(index, dtype=np.int64)
        sizes = self.size[index]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        if not len(index):
            return np.zeros(0, dtype=np.float32), offsets
        pieces = [self._f32[b][s:s + k] for b, s, k in
                  zip(self.buffer[index].tolist(), self.start[index].tolist(), sizes.tolist())]
        return np.concatenate(pieces), offsets
