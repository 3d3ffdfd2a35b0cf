"""Animation data rules: small classes with a code, a default severity and a
one-line description (usdchecker style). They return findings as data; the
library never prints or warns.

Two kinds of rule, by what they read:

* **Document rules** (``scope = "document"``, glTF only) read the raw JSON
  and the decoded accessors of a :class:`~tweenkit.io.gltf_read.GltfDocument`
  (:class:`DocumentContext`). They work on files the strict reader
  (:func:`tweenkit.load`) refuses, so a file with non-increasing times, a
  count mismatch or an unresolved reference gets findings instead of a bare
  error. Where the Khronos glTF-Validator has a code for the condition, the
  rule uses that exact code string. Like the validator, the data rules
  (negative or non-increasing times, non-unit quaternions, NaN) only read
  accessors that hold data (a ``bufferView`` or ``sparse``); an animation
  accessor without data reads as zeros, which
  ``TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA`` reports when the zeros break the
  sampler.
* **Scene rules** (``scope = "scene"``) read a loaded
  :class:`~tweenkit.model.scene.Scene` (glTF or USD, :class:`SceneContext`): what
  the validator leaves open (hemisphere flips, zero-length paths, redundant
  keys, key density against the target fps, gaps, channel ranges, USD Euler
  jumps and time-code rate).

``threshold`` and ``check`` pseudo-rules are emitted by :mod:`tweenkit.pipelines.check`
(the error thresholds, and the note that a refused file was not measured);
they are listed here so they can be listed and configured like the others.

Configuration (:class:`RuleConfig`): ``ignore`` and ``only`` take codes or
``fnmatch`` patterns (``TWEENKIT_*``); ``severity`` maps a code (or pattern)
to ``error``, ``warning``, ``info`` or ``off``.

USD metadata the USD rules read (see :mod:`tweenkit.io.usd_read`): a rotation
track's ``ops`` (a list of :class:`~tweenkit.io.usd_curves.RotationOp`:
``op_type``, ``name``, ``times`` in seconds, ``values`` in radians,
``animated``), the channel's ``source["prim"]``, and the document's
``tcps`` / ``tcps_source`` (the resolved timeCodesPerSecond and where it came
from; ``"timeCodesPerSecond"`` in the source means it was authored).
"""
from __future__ import annotations

import fnmatch
import re
from dataclasses import dataclass, field, fields, replace
from functools import partial

import numpy as np

from tweenkit.errors import InputError, UsageError
from tweenkit.model.arrays import median, sorted_unique
from tweenkit.rules.data import (
    AccessorColumns,
    TrackColumns,
    index_column,
    segment_any,
    take,
)

SEVERITIES = ("error", "warning", "info")
#: What ``--severity CODE=LEVEL`` accepts.
LEVELS = SEVERITIES + ("off",)

#: The validator's tolerance on |‖q‖ - 1| for rotation outputs.
UNIT_TOLERANCE = 0.00769
#: Two keys are duplicates when every component differs by at most this
#: (rotations compared up to sign: q and -q are the same rotation).
DUPLICATE_TOLERANCE = 1e-6
#: A rotation path whose un-normalized length comes below this "passes through zero".
ZERO_PATH_TOLERANCE = 1e-2
#: A gap between keys longer than this many median spacings is reported.
GAP_FACTOR = 10.0
#: Samples per interval when looking for a CUBICSPLINE rotation's smallest length.
CUBIC_SAMPLES = 64
#: Time tolerance (seconds) for "starts after" / "ends before" its animation.
TIME_TOLERANCE = 1e-6

_GLTF_PATHS = ("translation", "rotation", "scale", "weights")
_INTERPOLATIONS = ("STEP", "LINEAR", "CUBICSPLINE")
_TRS = ("translation", "rotation", "scale")


@dataclass
class Finding:
    """One thing a rule found. ``pointer`` is the JSON pointer (glTF) or prim /
    attribute path (USD) of the problem; ``channel`` the channel's own pointer
    when the finding concerns one channel; ``time`` is seconds and ``key`` the
    key index, when the finding concerns a key."""

    code: str
    severity: str
    message: str
    pointer: str = ""
    animation: str | None = None
    node: str | None = None
    time: float | None = None
    key: int | None = None
    channel: str | None = None

    def to_dict(self) -> dict:
        # Every field is a str, number or None: a shallow dict in field order is what
        # dataclasses.asdict returns, without its recursive copy (~10 µs per finding).
        return {name: getattr(self, name) for name in _FINDING_FIELDS}


_FINDING_FIELDS = tuple(f.name for f in fields(Finding))


class Rule:
    """A rule: ``code``, default ``severity``, one-line ``description`` and ``scope``
    (``"document"``, ``"scene"``, ``"threshold"`` or ``"check"``). ``check`` yields
    findings for a :class:`DocumentContext` or :class:`SceneContext`."""

    code = ""
    severity = "error"
    description = ""
    scope = "scene"
    #: True when the code is the Khronos glTF-Validator's own.
    validator = False

    def check(self, ctx):  # pragma: no cover - interface
        return iter(())

    def finding(self, message: str, **where) -> Finding:
        return Finding(self.code, self.severity, message, **where)


# ---------------------------------------------------------------------------------------------
# Safe access to raw JSON (any value may have any type)


def _list(v) -> list:
    return v if isinstance(v, list) else []


def _dict(v) -> dict:
    return v if isinstance(v, dict) else {}


def _index(v) -> int | None:
    return v if isinstance(v, int) and not isinstance(v, bool) and v >= 0 else None


def _g(x: float) -> str:
    return f"{x:.6g}"


def _span(times, k0: int, k1: int) -> str:
    if times is None or not 0 <= k0 < len(times) or not 0 <= k1 < len(times):
        return ""
    return f" ({_g(times[k0])}–{_g(times[k1])} s)"


def _at(times, k: int) -> str:
    return f" at {_g(times[k])} s" if times is not None and 0 <= k < len(times) else ""


def _time(times, k: int):
    return float(times[k]) if times is not None and 0 <= k < len(times) else None


# ---------------------------------------------------------------------------------------------
# The document model the document rules share


@dataclass
class SamplerInfo:
    anim: "AnimInfo"
    index: int
    where: str
    raw: dict
    interpolation: object
    input: object
    output: object
    #: Global sampler number (over all animations) and the context, for :attr:`users`.
    gid: int = -1
    ctx: "DocumentContext | None" = field(default=None, repr=False, compare=False)

    @property
    def users(self) -> list:
        """The channels that use this sampler, in order."""
        return self.ctx.users(self.gid) if self.ctx is not None else []

    @property
    def interp(self) -> str | None:
        """The interpolation when it is one glTF knows, else None."""
        return self.interpolation if isinstance(self.interpolation, str) and \
            self.interpolation in _INTERPOLATIONS else None

    @property
    def per_key(self) -> int:
        return 3 if self.interpolation == "CUBICSPLINE" else 1


@dataclass
class ChannelInfo:
    anim: "AnimInfo"
    index: int
    where: str
    raw: dict
    sampler_ref: object
    sampler: SamplerInfo | None
    node_ref: object
    node: int | None
    path: str | None
    pointer: str | None
    node_where: str
    raw_path: object = None


@dataclass
class AnimInfo:
    index: int
    label: str
    where: str
    #: Its samplers and channels: how many, and where they start in the context's columns.
    n_samplers: int = 0
    n_channels: int = 0
    first_sampler: int = 0
    first_channel: int = 0


_NODE_POINTER = re.compile(r"^/nodes/(\d+)/(rotation|translation|scale|weights)$")
#: Target path -> code in the channel columns (-1: none glTF knows).
_PATH_CODE = {p: i for i, p in enumerate(_GLTF_PATHS)}
_ROTATION, _WEIGHTS = _PATH_CODE["rotation"], _PATH_CODE["weights"]


def _node_pointer(pointer: str):
    m = _NODE_POINTER.match(pointer)
    return (int(m.group(1)), m.group(2)) if m else (None, None)


def _target(ch: dict, where: str, n_nodes: int):
    """(node_ref, node, path, pointer, node_where, raw path) of a channel's target."""
    target = _dict(ch.get("target"))
    path, pointer, node_ref, node_where = target.get("path"), None, target.get("node"), where + "/target/node"
    if path == "pointer":
        ext = _dict(_dict(target.get("extensions")).get("KHR_animation_pointer"))
        pointer = ext.get("pointer") if isinstance(ext.get("pointer"), str) else None
        node_ref, path = _node_pointer(pointer) if pointer else (None, None)
        node_where = where + "/target/extensions/KHR_animation_pointer/pointer"
    elif not (isinstance(path, str) and path in _GLTF_PATHS):
        path = None
    n = _index(node_ref)
    return node_ref, (n if n is not None and n < n_nodes else None), path, pointer, node_where, target.get("path")


class DocumentContext:
    """Raw glTF JSON plus decoded accessors, for the document rules; tolerant of any
    value of any type (a rule skips what it cannot read; the strict reader says why).

    The samplers and channels of all animations are numbered globally and held as
    columns (``s_*`` per sampler, ``c_*`` per channel, numpy arrays, -1 for "none");
    a rule screens them with numpy and builds :class:`SamplerInfo` /
    :class:`ChannelInfo` (:meth:`sampler_at`, :meth:`channel_at`) only for the few
    that may give a finding. :attr:`acc` holds the per-accessor columns
    (:class:`~tweenkit.rules.data.AccessorColumns`).

    ``data(i)`` decodes accessor ``i`` through the document (cached there) and
    returns None when it cannot; the failure is kept, and :meth:`unreadable`
    returns the first one no finding explains (a rule calls :meth:`explain` for
    an accessor whose decoding failure its finding accounts for). Only accessors
    that are not :attr:`acc`'s ``fast`` ones can fail, so a rule that skips a
    fast accessor its screen clears loses no failure.
    """

    def __init__(self, doc, fps: float | None = None):
        self.doc = doc
        self.file = str(doc.path)
        self.raw = doc.raw if isinstance(doc.raw, dict) else {}
        self.fps = fps
        self.accessors = _list(self.raw.get("accessors"))
        self.nodes = _list(self.raw.get("nodes"))
        self.meshes = _list(self.raw.get("meshes"))
        self.views = _list(self.raw.get("bufferViews"))
        self._failed: dict[int, InputError] = {}
        self._data: dict[int, np.ndarray | None] = {}
        self._explained: set[int] = set()
        self._samplers: dict[int, SamplerInfo] = {}
        self._channels: dict[int, ChannelInfo] = {}
        self._acc = None
        self._users = None
        self._screens: dict = {}
        self._model()

    # structure

    def _model(self) -> None:
        """``animations`` (AnimInfo per animation), and the sampler and channel columns."""
        out, s_raw, c_raw = [], [], []
        for ai, anim in enumerate(_list(self.raw.get("animations"))):
            anim = _dict(anim)
            name = anim.get("name")
            samplers = [s if isinstance(s, dict) else {} for s in _list(anim.get("samplers"))]
            channels = [c if isinstance(c, dict) else {} for c in _list(anim.get("channels"))]
            out.append(AnimInfo(ai, name if isinstance(name, str) and name else f"animation_{ai}",
                                f"/animations/{ai}", len(samplers), len(channels), len(s_raw), len(c_raw)))
            s_raw += samplers
            c_raw += channels
        self.animations, self._s_raw, self._c_raw = out, s_raw, c_raw
        n_s = np.array([a.n_samplers for a in out], dtype=np.int64)
        n_c = np.array([a.n_channels for a in out], dtype=np.int64)
        first_s = np.array([a.first_sampler for a in out], dtype=np.int64)

        # samplers: input and output accessor (index_column: -1 when not an index), interpolation
        self.s_anim = np.repeat(np.arange(len(out)), n_s)
        self.s_input = index_column([s.get("input") for s in s_raw])
        self.s_output = index_column([s.get("output") for s in s_raw])
        interp = [s.get("interpolation", "LINEAR") for s in s_raw]
        self.s_known = np.array([isinstance(x, str) and x in _INTERPOLATIONS for x in interp], dtype=bool)
        self.s_cubic = np.array([x == "CUBICSPLINE" for x in interp], dtype=bool)

        # channels: global sampler (-1: none), target node (-1: none) and path code (-1: none)
        self.c_anim = np.repeat(np.arange(len(out)), n_c)
        self.c_sampler_ref = index_column([c.get("sampler") for c in c_raw])
        own_n, own_first = n_s[self.c_anim], first_s[self.c_anim]
        self.c_sampler = np.where((self.c_sampler_ref >= 0) & (self.c_sampler_ref < own_n),
                                  own_first + np.minimum(self.c_sampler_ref, own_n), -1)
        targets = [t if isinstance(t, dict) else {} for t in (c.get("target") for c in c_raw)]
        paths = [t.get("path") for t in targets]
        self.c_node_ref = index_column([t.get("node") for t in targets])
        self.c_path = np.array([_PATH_CODE.get(p, -1) if type(p) is str else -1 for p in paths], dtype=np.int64)
        self.c_pointer = np.array([p == "pointer" for p in paths], dtype=bool)
        for h in np.flatnonzero(self.c_pointer).tolist():  # KHR_animation_pointer: rare, read one by one
            c = self.channel_at(h)
            self.c_node_ref[h] = index_column([c.node_ref])[0]
            self.c_path[h] = _PATH_CODE.get(c.path, -1)
        self.c_node = np.where((self.c_node_ref >= 0) & (self.c_node_ref < len(self.nodes)), self.c_node_ref, -1)

    def sampler_at(self, g: int) -> SamplerInfo:
        """The SamplerInfo of global sampler ``g`` (built on first use)."""
        s = self._samplers.get(g)
        if s is None:
            a = self.animations[int(self.s_anim[g])]
            si, raw = g - a.first_sampler, self._s_raw[g]
            s = self._samplers[g] = SamplerInfo(a, si, f"{a.where}/samplers/{si}", raw,
                                                raw.get("interpolation", "LINEAR"), raw.get("input"),
                                                raw.get("output"), g, self)
        return s

    def channel_at(self, h: int) -> ChannelInfo:
        """The ChannelInfo of global channel ``h`` (built on first use)."""
        c = self._channels.get(h)
        if c is None:
            a = self.animations[int(self.c_anim[h])]
            ci, raw = h - a.first_channel, self._c_raw[h]
            where = f"{a.where}/channels/{ci}"
            g = int(self.c_sampler[h])
            c = self._channels[h] = ChannelInfo(a, ci, where, raw, raw.get("sampler"),
                                                self.sampler_at(g) if g >= 0 else None,
                                                *_target(raw, where, len(self.nodes)))
        return c

    def users(self, g: int) -> list[ChannelInfo]:
        """The channels of global sampler ``g``, in order."""
        if self._users is None:
            order = np.argsort(self.c_sampler, kind="stable")
            self._users = order, self.c_sampler[order]
        order, sorted_s = self._users
        lo, hi = np.searchsorted(sorted_s, [g, g + 1])
        return [self.channel_at(h) for h in order[lo:hi].tolist()]

    def sampler_items(self, mask):
        """SamplerInfo of the samplers where ``mask`` holds, in order."""
        return [self.sampler_at(g) for g in np.flatnonzero(mask).tolist()]

    def channel_items(self, mask):
        """ChannelInfo of the channels where ``mask`` holds, in order."""
        return [self.channel_at(h) for h in np.flatnonzero(mask).tolist()]

    def samplers(self):
        return iter(self.sampler_items(np.ones(len(self.s_input), dtype=bool)))

    def channels(self):
        return iter(self.channel_items(np.ones(len(self.c_sampler), dtype=bool)))

    @property
    def acc(self):
        """Per-accessor columns (:class:`~tweenkit.rules.data.AccessorColumns`), built on first use
        (reading only the buffers that animation accessors use)."""
        if self._acc is None:
            used = np.zeros(len(self.accessors), dtype=bool)
            for refs in (self.s_input, self.s_output):
                used[refs[(refs >= 0) & (refs < len(used))]] = True
            self._acc = AccessorColumns(self.doc, self.accessors, self.views, self.raw, used)
        return self._acc

    def screen(self, name: str, make):
        """A per-file screen, computed once by ``make()`` and shared by the rules that use it."""
        if name not in self._screens:
            self._screens[name] = make()
        return self._screens[name]

    # accessors

    def accessor(self, i) -> dict | None:
        i = _index(i)
        if i is None or i >= len(self.accessors) or not isinstance(self.accessors[i], dict):
            return None
        return self.accessors[i]

    def count(self, i) -> int | None:
        c = _dict(self.accessor(i)).get("count")
        return c if isinstance(c, int) and not isinstance(c, bool) else None

    def has_data(self, i) -> bool:
        """The accessor holds data (a bufferView or sparse); without, it reads as zeros."""
        acc = self.accessor(i)
        return acc is not None and (acc.get("bufferView") is not None or acc.get("sparse") is not None)

    def data(self, i) -> np.ndarray | None:
        """Decoded accessor ``(count, width)``, or None (unresolved, no data, undecodable).

        FLOAT data comes as the stored float32 (a zero-copy view the reader shares):
        the checks here compare stored values, and float32 resolves the validator's
        tolerances with room to spare."""
        i = _index(i)
        if i in self._data:  # every rule asks again for the same accessors
            return self._data[i]
        self._data[i] = out = self._decode(i)
        return out

    def _decode(self, i) -> np.ndarray | None:
        if i is None or self.accessor(i) is None or not self.has_data(i) or i in self._failed:
            return None
        if not _known(self.accessor(i)):
            self._failed[i] = InputError(self.file, f"/accessors/{i}", f"unknown accessor format {_format(self.accessor(i))}")
            return None
        try:
            return self.doc.accessor(i, where=f"/accessors/{i}", float32=True)
        except InputError as exc:
            self._failed[i] = exc
            return None

    def explain(self, i) -> None:
        i = _index(i)
        if i is not None:
            self._explained.add(i)

    def unreadable(self) -> InputError | None:
        """The first accessor decoding failure that no finding explains."""
        for i, exc in sorted(self._failed.items()):
            if i not in self._explained:
                return exc
        return None

    def times(self, s: SamplerInfo) -> np.ndarray | None:
        t = self.data(s.input)
        return t[:, 0] if t is not None and t.shape[1] == 1 else None

    def node_name(self, n) -> str:
        n = _index(n)
        if n is not None and n < len(self.nodes):
            name = _dict(self.nodes[n]).get("name")
            if isinstance(name, str) and name:
                return name
        return f"node_{n}"

    def morph_targets(self, n) -> int | None:
        """Morph target count of node ``n``'s mesh; None when it has no (resolvable) mesh."""
        node = _dict(self.nodes[n]) if _index(n) is not None and n < len(self.nodes) else {}
        m = _index(node.get("mesh"))
        if m is None or m >= len(self.meshes):
            return None
        prims = _list(_dict(self.meshes[m]).get("primitives"))
        return max((len(_list(_dict(p).get("targets"))) for p in prims), default=0)

    # messages

    def subject(self, c: ChannelInfo) -> str:
        if c.path is None and c.pointer:
            what = c.pointer
        else:
            node = self.node_name(c.node) if c.node is not None else \
                ("(no target node)" if c.node_ref is None else f"node {c.node_ref!r}")
            what = f"{node} {c.path or repr(c.raw_path)}"
        return f"{c.anim.label} / {what} (channel {c.index})"

    def sampler_subject(self, s: SamplerInfo) -> str:
        users = ", ".join(self.subject(c).split(" / ", 1)[1] for c in s.users[:3])
        more = f" and {len(s.users) - 3} more" if len(s.users) > 3 else ""
        return f"{s.anim.label} sampler {s.index}" + (f" ({users}{more})" if users else "")

    def message(self, pointer: str, subject: str, text: str) -> str:
        return f"{self.file}: {pointer}: {subject}: {text}"

    def where(self, c: ChannelInfo, **kw) -> dict:
        return dict(animation=c.anim.label, node=self.node_name(c.node) if c.node is not None else None,
                    channel=c.where, **kw)

    def swhere(self, s: SamplerInfo, **kw) -> dict:
        c = s.users[0] if s.users else None
        return dict(animation=s.anim.label,
                    node=self.node_name(c.node) if c is not None and c.node is not None else None,
                    channel=c.where if c is not None else None, **kw)


# ---------------------------------------------------------------------------------------------
# Document rules: the validator's animation codes


class DocumentRule(Rule):
    """A document rule. Its ``check`` screens the context's columns with numpy for the
    samplers or channels that may give a finding (a superset: a screen may pass too
    many, never too few) and runs its per-item test and message on those only."""

    scope = "document"
    validator = True


def _missing(ctx: DocumentContext, refs: np.ndarray) -> np.ndarray:
    """Per reference: an index (``refs >= 0``) to no accessor object."""
    return (refs >= 0) & ~take(ctx.acc.exists, refs, False)


class UnresolvedReference(DocumentRule):
    code = "UNRESOLVED_REFERENCE"
    description = "a channel's sampler or target node, or a sampler's input or output accessor, does not exist"

    def check(self, ctx: DocumentContext):
        for s in ctx.sampler_items(_missing(ctx, ctx.s_input) | _missing(ctx, ctx.s_output)):
            for key in ("input", "output"):
                ref = getattr(s, key)
                if _index(ref) is not None and ctx.accessor(ref) is None:
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                                   f"{key} accessor {ref} does not exist ({len(ctx.accessors)} accessors)"),
                                       pointer=p, **ctx.swhere(s))
        dangling = ((ctx.c_sampler_ref >= 0) & (ctx.c_sampler < 0)) | ((ctx.c_node_ref >= 0) & (ctx.c_node < 0))
        for c in ctx.channel_items(dangling):
            if _index(c.sampler_ref) is not None and c.sampler is None:
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"sampler {c.sampler_ref} does not exist "
                                               f"({c.anim.n_samplers} samplers)"), pointer=p, **ctx.where(c))
            if _index(c.node_ref) is not None and c.node is None:
                yield self.finding(ctx.message(c.node_where, ctx.subject(c),
                                               f"target node {c.node_ref} does not exist ({len(ctx.nodes)} nodes)"),
                                   pointer=c.node_where, **ctx.where(c))


class DuplicateTargets(DocumentRule):
    code = "ANIMATION_DUPLICATE_TARGETS"
    description = "two channels of one animation target the same node property"

    def check(self, ctx):
        # Other KHR_animation_pointer targets (no node property) are not compared: the validator
        # does not compare them either.
        targeted = np.flatnonzero((ctx.c_node >= 0) & (ctx.c_path >= 0))
        key = (ctx.c_anim[targeted] * (len(ctx.nodes) + 1) + ctx.c_node[targeted]) * len(_GLTF_PATHS) \
            + ctx.c_path[targeted]
        _, first, inverse = np.unique(key, return_index=True, return_inverse=True)
        later = np.flatnonzero(first[inverse] != np.arange(len(key)))  # not the first with its target
        for j in later.tolist():
            o, c = ctx.channel_at(int(targeted[first[inverse[j]]])), ctx.channel_at(int(targeted[j]))
            p = f"{o.where}/target"
            yield self.finding(ctx.message(p, ctx.subject(o), f"same target as channel {c.index}; "
                                           "players apply only one of them"), pointer=p, **ctx.where(o))


def _node_flags(ctx: DocumentContext, test) -> np.ndarray:
    """Per channel: its target node exists and ``test(node dict)`` holds."""
    flags = np.array([bool(test(_dict(n))) for n in ctx.nodes], dtype=bool)
    return (ctx.c_node >= 0) & flags[np.maximum(ctx.c_node, 0)] if len(flags) else np.zeros(len(ctx.c_node), bool)


_TRS_CODES = [_PATH_CODE[p] for p in _TRS]


class BufferViewTooLong(DocumentRule):
    code = "BUFFER_VIEW_TOO_LONG"
    description = "a bufferView runs past the byteLength of its buffer (its data would be cut or invented)"

    def check(self, ctx):
        buffers = _list(ctx.raw.get("buffers"))
        if not ctx.views or not buffers:
            return
        blen = np.array([_int_or(_dict(b).get("byteLength"), -1) for b in buffers], dtype=np.int64)
        vb = np.array([_int_or(_dict(v).get("buffer"), -1) for v in ctx.views], dtype=np.int64)
        off = np.array([_int_or(_dict(v).get("byteOffset", 0), 0) for v in ctx.views], dtype=np.int64)
        vlen = np.array([_int_or(_dict(v).get("byteLength"), 0) for v in ctx.views], dtype=np.int64)
        known = (vb >= 0) & (vb < len(blen))
        cap = np.where(known, blen[np.clip(vb, 0, len(blen) - 1)], -1)
        for i in np.flatnonzero(known & (cap >= 0) & (off + vlen > cap)).tolist():
            p = f"/bufferViews/{i}/byteLength"
            yield self.finding(f"{ctx.file}: {p}: bufferView {i} (bytes {off[i]} to {off[i] + vlen[i]}) does not fit "
                               f"buffer {vb[i]} (byteLength {cap[i]})", pointer=p)


def _int_or(v, default: int) -> int:
    """``v`` when it is a usable non-negative int (not a bool, below 2^62), else ``default``."""
    return v if isinstance(v, int) and not isinstance(v, bool) and 0 <= v < (1 << 62) else default


class TargetNodeMatrix(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_MATRIX"
    description = "a channel animates translation, rotation or scale of a node defined by a matrix"

    def check(self, ctx):
        for c in ctx.channel_items(np.isin(ctx.c_path, _TRS_CODES) & _node_flags(ctx, lambda n: "matrix" in n)):
            if c.node is not None and c.path in _TRS and "matrix" in _dict(ctx.nodes[c.node]):
                p = f"{c.where}/target"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} has a matrix; TRS channels "
                                               "cannot animate it"), pointer=p, **ctx.where(c))


class WeightsNoMorphs(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS"
    description = "a weights channel targets a node whose mesh has no morph targets"

    def check(self, ctx):
        for c in ctx.channel_items((ctx.c_node >= 0) & (ctx.c_path == _WEIGHTS)):
            if c.node is not None and c.path == "weights" and not ctx.morph_targets(c.node):
                p = f"{c.where}/target"
                why = "has no mesh" if ctx.morph_targets(c.node) is None else "has a mesh without morph targets"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} {why}"), pointer=p, **ctx.where(c))


class TargetNodeSkin(DocumentRule):
    code = "ANIMATION_CHANNEL_TARGET_NODE_SKIN"
    severity = "warning"
    description = "translation, rotation or scale animated on a skinned mesh node has no effect"

    def check(self, ctx):
        skinned = _node_flags(ctx, lambda n: n.get("skin") is not None and n.get("mesh") is not None)
        for c in ctx.channel_items(np.isin(ctx.c_path, _TRS_CODES) & skinned):
            node = _dict(ctx.nodes[c.node]) if c.node is not None else {}
            if c.path in _TRS and node.get("skin") is not None and node.get("mesh") is not None and not c.pointer:
                p = f"{c.where}/target/path"
                yield self.finding(ctx.message(p, ctx.subject(c), f"node {c.node} is a skinned mesh; its own "
                                               "transform does not move it (animate its joints)"), pointer=p,
                                   **ctx.where(c))


class SamplerAccessorWithByteStride(DocumentRule):
    code = "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"
    description = "an animation sampler accessor's bufferView defines byteStride"

    def check(self, ctx):
        strided = ctx.acc.strided_view
        for s in ctx.sampler_items(take(strided, ctx.s_input, False) | take(strided, ctx.s_output, False)):
            for key in ("input", "output"):
                acc = ctx.accessor(getattr(s, key))
                v = _index(_dict(acc).get("bufferView"))
                if v is not None and v < len(ctx.views) and _dict(ctx.views[v]).get("byteStride") is not None:
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                                   f"{key} accessor {getattr(s, key)} uses bufferView {v}, which has "
                                                   f"byteStride {ctx.views[v].get('byteStride')!r}"),
                                       pointer=p, **ctx.swhere(s))


def _format(acc: dict) -> str:
    from tweenkit.io.accessors import COMPONENT_NAME

    ct = acc.get("componentType")
    name = COMPONENT_NAME.get(ct, repr(ct)) if isinstance(ct, int) else repr(ct)
    return f"{acc.get('type')!s} {name}{' normalized' if acc.get('normalized') else ''}"


def _known(acc: dict) -> bool:
    from tweenkit.io.accessors import COMPONENT_DTYPE, TYPE_WIDTH

    ct, ty = acc.get("componentType"), acc.get("type")
    return isinstance(ct, int) and ct in COMPONENT_DTYPE and isinstance(ty, str) and ty in TYPE_WIDTH


class InputInvalidFormat(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT"
    description = "an animation input accessor is not SCALAR FLOAT"

    def check(self, ctx):
        a = ctx.acc
        for s in ctx.sampler_items(take(a.exists & ~a.scalar_float, ctx.s_input, False)):
            acc = ctx.accessor(s.input)
            if acc is None:
                continue
            if acc.get("type") != "SCALAR" or acc.get("componentType") != 5126 or acc.get("normalized"):
                ctx.explain(s.input)
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s),
                                               f"input accessor {s.input} is {_format(acc)}; expected SCALAR FLOAT"),
                                   pointer=p, **ctx.swhere(s))


class InputWithoutBounds(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"
    description = "animation input accessors must define min and max"

    def check(self, ctx):
        a = ctx.acc
        for s in ctx.sampler_items(take(a.exists & ~a.bounds, ctx.s_input, False)):
            acc = ctx.accessor(s.input)
            if acc is not None and ("min" not in acc or "max" not in acc):
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"input accessor {s.input} has no "
                                               f"{'min/max' if 'min' not in acc and 'max' not in acc else ('min' if 'min' not in acc else 'max')}"),
                                   pointer=p, **ctx.swhere(s))


class InputTooFewElements(DocumentRule):
    code = "ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS"
    description = "a CUBICSPLINE sampler has fewer than 2 keys"

    def check(self, ctx):
        # count -1 in the column: not a non-negative int (the test below reads the JSON itself)
        for s in ctx.sampler_items(ctx.s_cubic & (take(ctx.acc.count, ctx.s_input, 2) < 2)):
            n = ctx.count(s.input)
            if s.interpolation == "CUBICSPLINE" and n is not None and n < 2:
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"CUBICSPLINE needs at least 2 keys, "
                                               f"input accessor {s.input} has {n}"), pointer=p, **ctx.swhere(s))


def _output_spec(ctx: DocumentContext, c: ChannelInfo):
    """(accessor type, allowed formats) for a channel's output, or None when unknown."""
    from tweenkit.io.accessors import OUTPUT_FORMATS

    return OUTPUT_FORMATS.get(c.path) if c.path in OUTPUT_FORMATS else None


def _channel_output(ctx: DocumentContext) -> np.ndarray:
    """Per channel: its sampler's output accessor reference (-1: no sampler or not an index)."""
    return take(ctx.s_output, ctx.c_sampler, -1)


def _channel_input(ctx: DocumentContext) -> np.ndarray:
    return take(ctx.s_input, ctx.c_sampler, -1)


class OutputInvalidFormat(DocumentRule):
    code = "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT"
    description = "an animation output accessor's type or component type does not fit the target path"

    def check(self, ctx):
        out = _channel_output(ctx)
        fits = np.zeros(len(out), dtype=bool)
        for path, code in _PATH_CODE.items():
            on = ctx.c_path == code
            if on.any():
                fits[on] = take(ctx.acc.output_ok(path), out[on], False)
        seen = set()
        for c in ctx.channel_items((ctx.c_path >= 0) & ~fits & ~_missing(ctx, out) & (out >= 0)):
            spec = _output_spec(ctx, c)
            acc = ctx.accessor(c.sampler.output) if c.sampler is not None else None
            if spec is None or acc is None:
                continue
            want, formats = spec
            ct, norm = acc.get("componentType"), bool(acc.get("normalized", False))
            ok = acc.get("type") == want and isinstance(ct, int) and not isinstance(ct, bool) and (ct, norm) in formats
            if not ok and (c.sampler.output, c.path) not in seen:
                seen.add((c.sampler.output, c.path))
                ctx.explain(c.sampler.output)
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {c.sampler.output} is "
                                               f"{_format(acc)}, not a valid {c.path} output ({want} FLOAT"
                                               f"{' or normalized integers' if len(formats) > 1 else ''})"),
                                   pointer=p, **ctx.where(c))


#: Counts at or above this go to the exact test (no int64 overflow in ``keys * 3``).
_COUNT_SCREEN_LIMIT = 1 << 40


class OutputInvalidCount(DocumentRule):
    code = "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT"
    description = "an animation output accessor's count does not match its input (× 3 for CUBICSPLINE, × morph targets)"

    def check(self, ctx):
        keys = take(ctx.acc.count, _channel_input(ctx), -1)
        have = take(ctx.acc.count, _channel_output(ctx), -1)
        per_key = np.where(take(ctx.s_cubic, ctx.c_sampler, False), 3, 1)
        odd = (keys >= _COUNT_SCREEN_LIMIT) | (have >= _COUNT_SCREEN_LIMIT) | (ctx.c_path == _WEIGHTS)
        maybe = (ctx.c_sampler >= 0) & (ctx.c_path >= 0) & (ctx.c_node >= 0) & take(ctx.s_known, ctx.c_sampler, False)
        for c in ctx.channel_items(maybe & (odd | (have != keys * per_key))):
            s = c.sampler
            if s is None or c.path is None or c.node is None or s.interp is None:
                continue
            keys, have = ctx.count(s.input), ctx.count(s.output)
            if keys is None or have is None or keys < 1 or have < 1 or ctx.accessor(s.output) is None:
                continue  # an empty accessor is TWEENKIT_SAMPLER_ACCESSOR_EMPTY's (the validator skips it too)
            width = 1
            if c.path == "weights":
                width = ctx.morph_targets(c.node)
                if not width:
                    continue
            want = keys * s.per_key * width
            if have != want:
                p = f"{c.where}/sampler"
                detail = f"{keys} {s.interpolation} key(s)" + (" × 3" if s.per_key == 3 else "") + \
                    (f" × {width} morph targets" if c.path == "weights" else "")
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {s.output} has {have} "
                                               f"element(s); {detail} need {want}"), pointer=p, **ctx.where(c))


# Data rules. Fast accessors (tightly packed FLOAT, see rule_data.AccessorColumns) are screened
# together from their stored floats; the per-accessor test below runs on the rest and on the
# fast ones a screen flags. The screens are computed once per file (ctx.screen).


def _first_uses(refs: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(positions, references) of the first occurrence of each valid reference, in order."""
    pos = np.flatnonzero(valid)
    _, first = np.unique(refs[pos], return_index=True)
    pos = np.sort(pos[first])
    return pos, refs[pos]


def _read_by_the_reader(idx: np.ndarray, known: dict) -> np.ndarray:
    """Which accessors of ``idx`` the reader has measured (keys of ``known``)."""
    return np.fromiter(map(known.__contains__, idx.tolist()), dtype=bool, count=len(idx))


def _input_screen(ctx: DocumentContext) -> dict:
    """Per accessor: fast SCALAR data with a negative time / a step that does not increase
    (the same float32 comparisons the rules make) / only finite times.

    Inputs the reader has checked (``checked_times``: finite, strictly increasing, the
    stored floats widened exactly to float64) need no second pass: their first time says
    whether any is negative."""
    a = ctx.acc
    idx = sorted_unique(ctx.s_input[(ctx.s_input >= 0) & (ctx.s_input < a.n)])
    idx = idx[a.fast[idx] & (a.width[idx] == 1)]
    negative = np.zeros(a.n, dtype=bool)
    stalls = np.zeros(a.n, dtype=bool)
    finite = np.zeros(a.n, dtype=bool)
    known = getattr(ctx.doc, "checked_times", None)
    if known:
        have = _read_by_the_reader(idx, known)
        negative[idx[have]] = np.fromiter((known[i][0] < 0 for i in idx[have].tolist()), dtype=bool,
                                          count=int(have.sum()))
        finite[idx[have]] = True
        idx = idx[~have]
    t, off = a.floats(idx)
    if len(idx):
        negative[idx] = segment_any(t < 0, off)
        steps = np.concatenate([[False], t[1:] <= t[:-1]])
        steps[off[:-1]] = False  # from one accessor into the next: not a step
        stalls[idx] = segment_any(steps, off)
        finite[idx] = ~segment_any(~np.isfinite(t), off)
    return {"clear": a.fast & (a.width == 1), "negative": negative, "stalls": stalls, "finite": finite}


def _input_data(ctx: DocumentContext, flagged: str):
    """(sampler, times) once per input accessor that holds data (first sampler using it),
    for the accessors the input screen does not clear of ``flagged``."""
    a = ctx.acc
    scr = ctx.screen("inputs", lambda: _input_screen(ctx))
    has = take(a.has_data, ctx.s_input, False)
    pos, refs = _first_uses(ctx.s_input, has)
    keep = ~scr["clear"][refs] | scr[flagged][refs]
    for g in pos[keep].tolist():
        s = ctx.sampler_at(g)
        t = ctx.times(s)
        if t is not None:
            yield s, t


class InputNegative(DocumentRule):
    code = "ACCESSOR_ANIMATION_INPUT_NEGATIVE"
    description = "animation key times must not be negative"

    def check(self, ctx):
        for s, t in _input_data(ctx, "negative"):
            bad = np.flatnonzero(t < 0)
            if len(bad):
                k = int(bad[0])
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"key {k} at {_g(t[k])} s is negative"
                                               + (f" ({len(bad)} negative keys)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=float(t[k]), key=k))


class InputNonIncreasing(DocumentRule):
    code = "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"
    description = "animation key times must increase strictly"

    def check(self, ctx):
        for s, t in _input_data(ctx, "stalls"):
            bad = np.flatnonzero(t[1:] <= t[:-1]) + 1
            if len(bad):
                k = int(bad[0])
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"key {k} at {_g(t[k])} s is not after "
                                               f"key {k - 1} at {_g(t[k - 1])} s"
                                               + (f" ({len(bad)} such keys)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=float(t[k]), key=k))


def _finite_screen(ctx: DocumentContext) -> np.ndarray:
    """Per accessor: fast, and every stored float finite. The input screen has read the
    times, and rotations the unit screen clears are finite (their squared norms are in
    range); the rest are read from the buffers."""
    a = ctx.acc
    clear = ctx.screen("unit", lambda: _unit_screen(ctx)) | ctx.screen("inputs", lambda: _input_screen(ctx))["finite"]
    refs = np.concatenate([ctx.s_input, ctx.s_output])
    idx = sorted_unique(refs[(refs >= 0) & (refs < a.n)])
    rest = idx[a.fast[idx] & ~clear[idx]]
    clear[rest] = ~a.nonfinite(rest)
    return clear


class InvalidFloat(DocumentRule):
    code = "ACCESSOR_INVALID_FLOAT"
    description = "an animation accessor holds NaN or infinite values"

    def check(self, ctx):
        clear = ctx.screen("finite", lambda: _finite_screen(ctx))
        # Sampler references in rule order (input, output of sampler 0, then of sampler 1, ...),
        # each accessor at its first use; the screen clears the fast, finite ones.
        refs = np.stack([ctx.s_input, ctx.s_output], axis=1).reshape(-1)
        pos, refs = _first_uses(refs, refs >= 0)
        for p_ in pos[~take(clear, refs, False)].tolist():
            s, key = ctx.sampler_at(p_ // 2), ("input", "output")[p_ % 2]
            i = _index(getattr(s, key))
            a = ctx.data(i)
            if a is None:
                continue
            bad = np.flatnonzero(~np.all(np.isfinite(a), axis=1))
            if len(bad):
                e = int(bad[0])
                t = ctx.times(s)
                k = e if key == "input" else (e // (len(a) // len(t)) if t is not None and len(t)
                                              and len(a) % len(t) == 0 else None)
                p = f"{s.where}/{key}"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"{key} accessor {i} element {e} "
                                               + (f"(key {k}{_at(t, k)}) " if k is not None else "")
                                               + f"is {a[e].tolist()}"
                                               + (f"; {len(bad)} such elements" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.swhere(s, time=_time(t, k) if k is not None else None,
                                                           key=k))


#: The unit screen flags keys within this of the tolerance (float32 norms are good to ~1e-7).
_UNIT_SCREEN_MARGIN = 1e-4


def _unit_screen(ctx: DocumentContext) -> np.ndarray:
    """Per accessor: fast VEC4 data whose every row is a unit quaternion well inside the
    tolerance (so no key set of it, values or CUBICSPLINE triplets, can be non-unit).

    The reader has measured the outputs of its LINEAR and STEP rotation channels
    (``unit_error``: the largest |‖q‖ − 1| of the stored rows, float32 norms like the
    exact test's); the same bounds clear those without reading them again."""
    a = ctx.acc
    out = _channel_output(ctx)[ctx.c_path == _ROTATION]
    idx = sorted_unique(out[(out >= 0) & (out < a.n)])
    idx = idx[a.fast[idx] & (a.width[idx] == 4)]
    clear = np.zeros(a.n, dtype=bool)
    known = getattr(ctx.doc, "unit_error", None)
    if known:  # measured by the reader: every stored row within the screen's bounds
        have = _read_by_the_reader(idx, known)
        err = np.fromiter(map(known.__getitem__, idx[have].tolist()), dtype=np.float64, count=int(have.sum()))
        clear[idx[have]] = err <= UNIT_TOLERANCE - _UNIT_SCREEN_MARGIN   # NaN: False
        idx = idx[~have]
    lo, hi = (1 - UNIT_TOLERANCE + _UNIT_SCREEN_MARGIN) ** 2, (1 + UNIT_TOLERANCE - _UNIT_SCREEN_MARGIN) ** 2
    for group, v, off in a.chunks(idx):
        # squared norms in float32 (error ~1e-7, far inside the margin); no sqrt needed
        with np.errstate(over="ignore", invalid="ignore"):  # huge or inf keys: the exact test's
            sq = v * v
            n2 = (sq[0::4] + sq[1::4]) + (sq[2::4] + sq[3::4])
        if n2.min() >= lo and n2.max() <= hi:  # the usual case; NaN fails both tests
            clear[group] = True
        else:
            clear[group] = ~segment_any(~((n2 >= lo) & (n2 <= hi)), off // 4)  # NaN, inf: the exact test
    return clear


class NonUnitQuaternion(DocumentRule):
    code = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
    description = f"rotation keys must be unit quaternions (|‖q‖ - 1| ≤ {UNIT_TOLERANCE}; CUBICSPLINE: the values)"

    def check(self, ctx):
        clear = ctx.screen("unit", lambda: _unit_screen(ctx))
        seen = set()
        for c in ctx.channel_items((ctx.c_path == _ROTATION) & ~take(clear, _channel_output(ctx), False)):
            s = c.sampler
            if c.path != "rotation" or s is None or s.interp is None or (_index(s.output), s.per_key) in seen:
                continue
            out = ctx.data(s.output)
            if out is None or out.shape[1] != 4:
                continue
            seen.add((_index(s.output), s.per_key))
            if s.per_key == 3:
                if len(out) % 3:
                    continue
                out = out[1::3]
            with np.errstate(invalid="ignore"):
                n = np.sqrt(np.einsum("ij,ij->i", out, out))
                dev = np.abs(n - 1.0)
            bad = np.flatnonzero(dev > UNIT_TOLERANCE)  # NaN compares False: ACCESSOR_INVALID_FLOAT's job
            if not len(bad):
                continue
            k = int(bad[0])
            t = ctx.times(s)
            worst = int(bad[np.argmax(dev[bad])])
            zero = int(np.sum(n[bad] < 1e-12))
            p = f"{c.where}/sampler"
            what = "zero-length" if n[k] < 1e-12 else f"length {n[k]:.6g}"
            yield self.finding(ctx.message(p, ctx.subject(c), f"key {k}{_at(t, k)} is {what} (tolerance "
                                           f"{UNIT_TOLERANCE}); {len(bad)} of {len(n)} key(s) non-unit, worst key "
                                           f"{worst} length {n[worst]:.6g}" + (f", {zero} zero-length" if zero else "")),
                               pointer=p, **ctx.where(c, time=_time(t, k), key=k))


# Document rules beyond the validator


class SamplerAccessorWithoutData(DocumentRule):
    code = "TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA"
    validator = False
    description = ("an animation accessor without bufferView or sparse reads as zeros: key times all 0, "
                   "or zero-length rotations")

    def check(self, ctx):
        a = ctx.acc
        empty = a.exists & ~a.has_data
        seen = set()
        for s in ctx.sampler_items(take(empty, ctx.s_input, False)):
            i = _index(s.input)
            n = ctx.count(i)
            if ctx.accessor(i) is not None and not ctx.has_data(i) and n is not None and n >= 2 and i not in seen:
                seen.add(i)
                p = f"{s.where}/input"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"input accessor {i} has no bufferView: "
                                               f"its {n} key times are all 0"), pointer=p, **ctx.swhere(s, key=1, time=0.0))
        for c in ctx.channel_items((ctx.c_path == _ROTATION) & take(empty, _channel_output(ctx), False)):
            s = c.sampler
            if c.path == "rotation" and s is not None and ctx.accessor(s.output) is not None \
                    and not ctx.has_data(s.output) and (c.where, s.output) not in seen:
                seen.add((c.where, s.output))
                p = f"{c.where}/sampler"
                yield self.finding(ctx.message(p, ctx.subject(c), f"output accessor {s.output} has no bufferView: "
                                               "every rotation key is a zero-length quaternion"),
                                   pointer=p, **ctx.where(c, key=0))


class UnknownInterpolation(DocumentRule):
    code = "TWEENKIT_SAMPLER_INTERPOLATION_UNKNOWN"
    validator = False
    description = "a sampler's interpolation is not STEP, LINEAR or CUBICSPLINE"

    def check(self, ctx):
        for s in ctx.sampler_items(~ctx.s_known):
            if s.interp is None:
                p = f"{s.where}/interpolation"
                yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"interpolation {s.interpolation!r} is "
                                               "not STEP, LINEAR or CUBICSPLINE"), pointer=p, **ctx.swhere(s))


class SamplerAccessorEmpty(DocumentRule):
    code = "TWEENKIT_SAMPLER_ACCESSOR_EMPTY"
    validator = False
    description = "a sampler's input or output accessor has count 0 (or no valid count): the sampler has no keys"

    def check(self, ctx):
        a = ctx.acc
        keyless = a.exists & (a.count < 1)  # count -1: not a non-negative int
        for s in ctx.sampler_items(take(keyless, ctx.s_input, False) | take(keyless, ctx.s_output, False)):
            for key in ("input", "output"):
                i = getattr(s, key)
                acc = ctx.accessor(i)
                if acc is None:
                    continue
                n = acc.get("count")
                if not (isinstance(n, int) and not isinstance(n, bool) and n >= 1):
                    ctx.explain(i)
                    if key == "input":
                        ctx.explain(s.output)  # an output without keys is moot
                    p = f"{s.where}/{key}"
                    yield self.finding(ctx.message(p, ctx.sampler_subject(s), f"{key} accessor {i} has count "
                                                   f"{n!r}: no keys"), pointer=p, **ctx.swhere(s))


# ---------------------------------------------------------------------------------------------
# Scene rules


class SceneContext:
    """A loaded scene (glTF or USD) and the target fps of a check (None: not known).

    ``items`` lists ``(animation, channel)`` in rule order; :attr:`cols` holds the
    per-track arrays the rules share (:class:`~tweenkit.rules.data.TrackColumns`,
    indexed like ``items``), computed on first use.
    """

    def __init__(self, scene, fps: float | None = None):
        self.scene = scene
        self.fps = fps
        self.file = str(scene.path)
        self.items = [(anim, ch) for anim in scene.animations for ch in anim.channels]
        self._cols = None

    @property
    def cols(self):
        if self._cols is None:
            self._cols = TrackColumns([ch.track for _, ch in self.items])
        return self._cols

    def channels(self):
        return iter(self.items)

    def indexed(self, mask):
        """``(i, animation, channel)`` for the tracks where ``mask`` (per track) holds, in order."""
        for i in np.flatnonzero(mask).tolist():
            yield (i,) + self.items[i]

    def pointer(self, anim, ch, part: str = "output") -> str:
        """glTF: the sampler's ``input`` / ``output`` pointer; USD: the attribute path."""
        s = ch.track.meta.get("sampler") if isinstance(ch.track.meta, dict) else None
        if self.scene.format == "gltf" and s is not None:
            return f"/animations/{anim.index}/samplers/{s}/{part}"
        return ch.where

    def subject(self, anim, ch) -> str:
        i = ch.source.get("channel") if isinstance(ch.source, dict) else None
        tail = f" (channel {i})" if i is not None and self.scene.format == "gltf" else ""
        return f"{anim.label} / {self.scene.node_name(ch.node)} {ch.path}{tail}"

    def message(self, pointer: str, subject: str, text: str) -> str:
        return f"{self.file}: {pointer}: {subject}: {text}"

    def where(self, anim, ch, **kw) -> dict:
        return dict(animation=anim.label, node=self.scene.node_name(ch.node), channel=ch.where or None, **kw)


def _cubic_min_length(tr, chunk: int = 2048) -> np.ndarray:
    """Smallest length of the un-normalized Hermite curve per interval (sampled), ``(K-1,)``."""
    s = np.linspace(0, 1, CUBIC_SAMPLES + 1)[None, :, None]
    h00, h10, h01, h11 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s, -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
    out = []
    for a in range(0, tr.keys - 1, chunk):
        b = min(a + chunk, tr.keys - 1)
        td = np.diff(tr.times[a:b + 1])[:, None, None]
        p = (h00 * tr.values[a:b, None] + td * h10 * tr.out_tangents[a:b, None]
             + h01 * tr.values[a + 1:b + 1, None] + td * h11 * tr.in_tangents[a + 1:b + 1, None])
        out.append(np.min(np.linalg.norm(p, axis=2), axis=1))
    return np.concatenate(out) if out else np.zeros(0)


class OppositeHemispheres(Rule):
    code = "TWEENKIT_ROTATION_HEMISPHERE_FLIP"
    severity = "warning"
    description = "adjacent rotation keys in opposite hemispheres (dot < 0) spin nlerp players the long way"

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        # The screen clears most tracks; the rest are checked here, in their stored dtype.
        for _, anim, ch in ctx.indexed(~cols.screened | cols.hemisphere_suspect):
            tr = ch.track
            if ch.path != "rotation" or tr.keys < 2 or tr.interpolation == "STEP":
                continue
            d = np.einsum("ij,ij->i", tr.values[1:], tr.values[:-1])
            bad = np.flatnonzero(d < 0)
            if len(bad):
                k = int(bad[0]) + 1
                p = ctx.pointer(anim, ch)
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys {k - 1}→{k}{_span(tr.times, k - 1, k)} "
                                               f"are in opposite hemispheres (dot {d[k - 1]:.3g}); {len(bad)} such "
                                               f"pair(s) of {tr.keys - 1}"),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


class ThroughZero(Rule):
    code = "TWEENKIT_ROTATION_THROUGH_ZERO"
    severity = "warning"
    description = (f"a rotation's interpolation passes within {ZERO_PATH_TOLERANCE} of a zero-length quaternion "
                   "(antipodal LINEAR keys under nlerp; CUBICSPLINE tangents)")

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        for _, anim, ch in ctx.indexed(~cols.screened | cols.through_zero_suspect):
            tr = ch.track
            if ch.path != "rotation" or tr.keys < 2 or tr.interpolation == "STEP":
                continue
            if tr.interpolation == "LINEAR":
                # Componentwise lerp between unit keys: smallest length sqrt((1 + dot) / 2) at the midpoint.
                d = np.einsum("ij,ij->i", tr.values[1:], tr.values[:-1])
                low = np.sqrt(np.clip((1 + d) / 2, 0, None))
                how = "antipodal keys: a componentwise lerp (nlerp) passes through zero at the midpoint"
            else:
                low = _cubic_min_length(tr)
                how = "the Hermite curve comes close to zero, where its normalized rotation is undefined"
            bad = np.flatnonzero(low < ZERO_PATH_TOLERANCE)
            if len(bad):
                k = int(bad[0])
                p = ctx.pointer(anim, ch)
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"between keys {k}→{k + 1}"
                                               f"{_span(tr.times, k, k + 1)} the length falls to {low[k]:.3g}: {how}"
                                               + (f"; {len(bad)} such interval(s)" if len(bad) > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


def _per_animation(rule: Rule, ctx: SceneContext, hits: dict, what: str, saved: str | None = None):
    """One finding per animation for per-channel hits ``{id(anim): (anim, [(channel, keys saved, key, text)])}``:
    the message counts them and names the first (or the one that saves most). ``text`` may be
    a callable of no arguments: only the named hit's text is then formatted."""
    for anim, items in hits.values():
        if not items:
            continue
        ch, n, k, text = max(items, key=lambda x: x[1]) if saved else items[0]
        if callable(text):
            text = text()
        p = ctx.pointer(anim, ch, "input" if saved is None else "output")
        total = sum(x[1] for x in items)
        head = f"{len(items)} channel(s) {what}" + (f"; {total} {saved}" if saved else "")
        names = ", ".join(f"{ctx.scene.node_name(c.node)} {c.path}" for c, *_ in items[:4])
        names += f" and {len(items) - 4} more" if len(items) > 4 else ""
        yield rule.finding(ctx.message(p, ctx.subject(anim, ch), f"{text}; {head} in {anim.label} ({names})"),
                           pointer=p, **ctx.where(anim, ch, time=float(ch.track.times[k]), key=k))


class DuplicateKeys(Rule):
    code = "TWEENKIT_DUPLICATE_KEYS"
    severity = "info"
    description = "consecutive keys that repeat their neighbours add nothing to the curve and could be saved"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        cols = ctx.cols
        # Only a track with some key equal to its predecessor can repeat a neighbour.
        for i, anim, ch in ctx.indexed((cols.keys >= 3) & ~cols.constant & cols.any_same):
            tr = ch.track
            if tr.interpolation == "CUBICSPLINE":
                continue
            same = cols.same(i)
            if tr.interpolation == "STEP":
                redundant = np.flatnonzero(same) + 1  # a STEP key equal to the previous changes nothing
            else:
                redundant = np.flatnonzero(same[:-1] & same[1:]) + 1  # equal to both neighbours
            if len(redundant):
                k = int(redundant[0])
                hits.setdefault(id(anim), (anim, []))[1].append(
                    (ch, len(redundant), k, f"{len(redundant)} of {tr.keys} keys repeat their neighbours "
                                            f"(first: key {k}{_at(tr.times, k)})"))
        yield from _per_animation(self, ctx, hits, "with repeated keys", "keys could be saved")


class ConstantTrack(Rule):
    code = "TWEENKIT_CONSTANT_TRACK"
    severity = "info"
    description = "every key of a channel holds the same value: one key would do"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        # Robot has 1,597 constant tracks of 1,806; the message names one per animation, so only
        # its text is formatted (the floats of _span are most of this rule's cost).
        for _, anim, ch in ctx.indexed(ctx.cols.constant):
            tr = ch.track
            hits.setdefault(id(anim), (anim, []))[1].append((ch, tr.keys - 1, 0, partial(_constant_text, tr)))
        yield from _per_animation(self, ctx, hits, "hold one value", "keys could be saved")


def _constant_text(tr) -> str:
    return f"all {tr.keys} keys hold the same value{_span(tr.times, 0, tr.keys - 1)}"


class DenserThanFps(Rule):
    code = "TWEENKIT_KEYS_DENSER_THAN_FPS"
    severity = "warning"
    description = "source keys are denser than the target fps: resampling drops motion between frames (aliasing)"

    def check(self, ctx: SceneContext):
        if not ctx.fps:
            return
        cols = ctx.cols
        med = cols.median_dt
        with np.errstate(divide="ignore", invalid="ignore"):
            fast = (cols.keys >= 3) & ~cols.constant & (med > 0) & (1.0 / med > ctx.fps * (1 + 1e-3))
        by_anim: dict = {}
        for i, anim, ch in ctx.indexed(fast):
            by_anim.setdefault(id(anim), (anim, []))[1].append((float(med[i]), ch))
        for anim, dense in by_anim.values():
            if dense:
                med, ch = min(dense, key=lambda x: x[0])
                p = ctx.pointer(anim, ch, "input")
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys every {med * 1000:.3g} ms (~{1 / med:.4g} "
                                               f"fps) are denser than the {ctx.fps:g} fps target: {ch.track.keys} keys "
                                               f"over {_g(ch.track.end - ch.track.start)} s become about "
                                               f"{int((ch.track.end - ch.track.start) * ctx.fps) + 1} frames"
                                               + (f"; {len(dense)} channel(s) of {anim.label} are denser"
                                                  if len(dense) > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(ch.track.times[0]), key=0))


class LongGap(Rule):
    code = "TWEENKIT_LONG_KEY_GAP"
    severity = "warning"
    description = f"a gap between keys longer than {GAP_FACTOR:g}× the channel's median key spacing"

    def check(self, ctx: SceneContext):
        cols = ctx.cols
        with np.errstate(invalid="ignore"):
            gap = (cols.keys >= 4) & ~cols.constant & (cols.median_dt > 0) & \
                (cols.max_dt > GAP_FACTOR * cols.median_dt)
        for _, anim, ch in ctx.indexed(gap):
            tr = ch.track
            dt = np.diff(tr.times)
            med = median(dt)
            if med <= 0:
                continue
            k = int(np.argmax(dt))
            if dt[k] > GAP_FACTOR * med:
                n = int(np.sum(dt > GAP_FACTOR * med))
                p = ctx.pointer(anim, ch, "input")
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"keys {k}→{k + 1}{_span(tr.times, k, k + 1)} "
                                               f"are {_g(dt[k])} s apart, {dt[k] / med:.3g}× the median spacing "
                                               f"{_g(med)} s" + (f"; {n} such gaps" if n > 1 else "")),
                                   pointer=p, **ctx.where(anim, ch, time=float(tr.times[k]), key=k))


class ChannelStartsLate(Rule):
    code = "TWEENKIT_CHANNEL_STARTS_AFTER_ANIMATION"
    severity = "info"
    description = "a channel's first key comes after its animation starts (players hold the first value until then)"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        for anim in ctx.scene.animations:
            start = anim.start
            for ch in anim.channels:
                tr = ch.track
                if tr.keys >= 2 and tr.start > start + TIME_TOLERANCE:
                    hits.setdefault(id(anim), (anim, []))[1].append(
                        (ch, 1, 0, f"key 0 at {_g(tr.start)} s comes {_g(tr.start - start)} s after the "
                                   f"animation starts at {_g(start)} s"))
        yield from _per_animation(self, ctx, hits, "start late")


class ChannelEndsEarly(Rule):
    code = "TWEENKIT_CHANNEL_ENDS_BEFORE_ANIMATION"
    severity = "info"
    description = "a channel's last key comes before its animation ends (players hold the last value after it)"

    def check(self, ctx: SceneContext):
        hits: dict = {}
        for anim in ctx.scene.animations:
            end = anim.end
            for ch in anim.channels:
                tr = ch.track
                if tr.keys >= 2 and tr.end < end - TIME_TOLERANCE:
                    k = tr.keys - 1
                    hits.setdefault(id(anim), (anim, []))[1].append(
                        (ch, 1, k, f"key {k} at {_g(tr.end)} s comes {_g(end - tr.end)} s before the "
                                   f"animation ends at {_g(end)} s"))
        yield from _per_animation(self, ctx, hits, "end early")


_EULER_OPS = {"rotateX", "rotateY", "rotateZ", "rotateXYZ", "rotateXZY", "rotateYXZ", "rotateYZX",
              "rotateZXY", "rotateZYX"}


class UsdEulerJump(Rule):
    code = "TWEENKIT_USD_EULER_JUMP"
    severity = "warning"
    description = ("an authored USD rotate* op jumps 180° or more between samples: USD interpolates the angle "
                   "itself, so the in-between spins the long way")

    def check(self, ctx: SceneContext):
        if ctx.scene.format != "usd":
            return
        for anim, ch in ctx.channels():
            for op in getattr(ch.track, "ops", None) or ():
                if getattr(op, "op_type", None) not in _EULER_OPS or not getattr(op, "animated", False):
                    continue
                v = np.asarray(op.values, dtype=np.float64).reshape(len(op.times), -1)
                if len(v) < 2:
                    continue
                jump = np.degrees(np.abs(np.diff(v, axis=0)))
                bad = np.flatnonzero(np.any(jump >= 180.0 - 1e-9, axis=1))
                if not len(bad):
                    continue
                k = int(bad[0]) + 1
                worst = float(jump[k - 1].max())
                prim = ch.source.get("prim") if isinstance(ch.source, dict) else None
                p = f"{prim}.{op.name}" if prim else ch.where
                yield self.finding(ctx.message(p, ctx.subject(anim, ch), f"{op.op_type} samples {k - 1}→{k}"
                                               f"{_span(op.times, k - 1, k)} jump {worst:.4g}°; "
                                               f"{len(bad)} such jump(s)"),
                                   pointer=p, **ctx.where(anim, ch, time=float(op.times[k]), key=k))


class UsdTcpsNotAuthored(Rule):
    code = "TWEENKIT_USD_TCPS_NOT_AUTHORED"
    severity = "warning"
    description = "an animated USD stage has no authored timeCodesPerSecond (tools disagree on the fallback)"

    def check(self, ctx: SceneContext):
        scene = ctx.scene
        if scene.format != "usd" or not any(ch.track.keys >= 2 for _, ch in ctx.channels()):
            return
        doc = scene.document
        source = getattr(doc, "tcps_source", None)
        if source is not None:
            authored = "timeCodesPerSecond" in str(source)
        else:
            layer = getattr(doc, "root_layer", None)
            try:
                authored = bool(layer.HasTimeCodesPerSecond()) if layer is not None else True
            except Exception:  # noqa: BLE001 - an unexpected layer object: nothing to say
                authored = True
        if not authored:
            tcps = getattr(doc, "tcps", None)
            got = f"{source}: {tcps:g} time codes per second" if isinstance(tcps, (int, float)) and source \
                else "the fallback"
            yield self.finding(ctx.message("/", "stage", f"animated, but timeCodesPerSecond is not authored; "
                                           f"tweenkit used {got}"), pointer="/")


# Pseudo-rules: emitted by tweenkit.pipelines.check, listed and configured like the others.


class MaxAngleExceeded(Rule):
    code = "TWEENKIT_MAX_ANGLE_EXCEEDED"
    scope = "threshold"
    description = "the resampled curve strays from the source by more than --max-angle (degrees)"


class MaxDistanceExceeded(Rule):
    code = "TWEENKIT_MAX_DISTANCE_EXCEEDED"
    scope = "threshold"
    description = "a virtual vertex at the shell distance strays by more than --max-distance (scene units)"


class NotMeasured(Rule):
    code = "TWEENKIT_NOT_MEASURED"
    severity = "info"
    scope = "check"
    description = "spec errors stop tweenkit from reading the animation, so it was not resampled or measured"


#: Every rule, in the order findings are reported.
RULES: tuple[Rule, ...] = (
    UnresolvedReference(), SamplerAccessorEmpty(), UnknownInterpolation(), InputInvalidFormat(), InputWithoutBounds(),
    InputTooFewElements(), SamplerAccessorWithByteStride(), OutputInvalidFormat(), OutputInvalidCount(),
    DuplicateTargets(), BufferViewTooLong(), TargetNodeMatrix(), WeightsNoMorphs(), TargetNodeSkin(),
    InputNegative(), InputNonIncreasing(), InvalidFloat(), NonUnitQuaternion(), SamplerAccessorWithoutData(),
    OppositeHemispheres(), ThroughZero(), DuplicateKeys(), ConstantTrack(), DenserThanFps(), LongGap(),
    ChannelStartsLate(), ChannelEndsEarly(), UsdEulerJump(), UsdTcpsNotAuthored(),
    MaxAngleExceeded(), MaxDistanceExceeded(), NotMeasured(),
)
RULES_BY_CODE = {r.code: r for r in RULES}
CODES = tuple(RULES_BY_CODE)


# ---------------------------------------------------------------------------------------------
# Configuration


def split_codes(value) -> tuple[str, ...]:
    """``"A,B"``, ``["A", "B,C"]`` or None -> ``("A", "B", "C")`` (upper-cased, blanks dropped)."""
    if value is None:
        return ()
    items = [value] if isinstance(value, str) else list(value)
    out = []
    for item in items:
        out += [p.strip().upper() for p in str(item).split(",") if p.strip()]
    return tuple(out)


def match_codes(pattern: str) -> list[str]:
    """Codes matching a code or fnmatch pattern (``TWEENKIT_*``), in rule order."""
    return [c for c in CODES if fnmatch.fnmatchcase(c, pattern.upper())]


def check_codes(patterns, what: str) -> tuple[str, ...]:
    """Patterns that each match some code; UsageError naming ``what`` otherwise."""
    patterns = split_codes(patterns)
    for p in patterns:
        if not match_codes(p):
            raise UsageError(f"{what}: unknown rule code {p!r}; `tweenkit rules` lists them")
    return patterns


def parse_severity(value, what: str = "`severity`") -> tuple[tuple[str, str], ...]:
    """``"A=warning,B=off"``, ``["A=warning"]``, ``{"A": "warning"}`` or ``[("A", "warning")]``
    -> ``(("A", "warning"), ...)``."""
    if value is None:
        return ()
    if isinstance(value, dict):
        pairs = list(value.items())
    elif not isinstance(value, str) and all(isinstance(v, (tuple, list)) and len(v) == 2 for v in value):
        pairs = [tuple(v) for v in value]
    else:
        pairs = []
        for item in split_codes(value):
            code, eq, level = item.partition("=")
            if not eq:
                raise UsageError(f"{what}: expected CODE=LEVEL ({'|'.join(LEVELS)}), got {item!r}")
            pairs.append((code, level))
    out = []
    for code, level in pairs:
        code, level = str(code).strip().upper(), str(level).strip().lower()
        if level not in LEVELS:
            raise UsageError(f"{what}: {code}={level!r}: the level must be one of {', '.join(LEVELS)}")
        check_codes([code], what)
        out.append((code, level))
    return tuple(out)


@dataclass(frozen=True)
class RuleConfig:
    """Which rules run and at what severity.

    ``only`` (None: all) keeps the codes it matches; ``ignore`` drops the
    codes it matches; ``severity`` sets a level per code or pattern, in order
    (a later entry wins), and ``off`` drops the rule. Entries are codes or
    fnmatch patterns (``TWEENKIT_*``).
    """

    ignore: tuple = ()
    only: tuple | None = None
    severity: tuple = ()

    def level(self, code: str) -> str | None:
        """The effective severity of ``code``, or None when it is switched off."""
        if self.only is not None and not any(fnmatch.fnmatchcase(code, p) for p in self.only):
            return None
        if any(fnmatch.fnmatchcase(code, p) for p in self.ignore):
            return None
        rule = RULES_BY_CODE.get(code)
        level = rule.severity if rule is not None else "error"
        for pattern, lv in self.severity:
            if fnmatch.fnmatchcase(code, pattern):
                level = lv
        return None if level == "off" else level

    def apply(self, findings) -> list[Finding]:
        out = []
        for f in findings:
            lv = self.level(f.code)
            if lv is not None:
                out.append(f if lv == f.severity else replace(f, severity=lv))
        return out

    def enabled(self, rules=RULES):
        return [r for r in rules if self.level(r.code) is not None]


ALL_RULES = RuleConfig()


def make_config(ignore=None, only=None, severity=None) -> RuleConfig:
    """A validated :class:`RuleConfig` from CLI-style values (UsageError on unknown codes or levels)."""
    only_codes = check_codes(only, "`only`") if only is not None else ()
    return RuleConfig(check_codes(ignore, "`ignore`"), only_codes or None, parse_severity(severity))


# ---------------------------------------------------------------------------------------------
# Running the rules


def check_document(doc, config: RuleConfig = ALL_RULES, fps: float | None = None,
                   rules=RULES) -> tuple[list[Finding], InputError | None]:
    """Run the document rules over a :class:`~tweenkit.io.gltf_read.GltfDocument`.

    Returns the findings (configured severities) and the first accessor that
    could not be decoded with no finding to explain it (its InputError), or None.
    """
    ctx = DocumentContext(doc, fps)
    found = []
    for rule in config.enabled(rules):
        if rule.scope == "document":
            found += list(rule.check(ctx))
    return config.apply(found), ctx.unreadable()


def scene_findings(scene, config: RuleConfig = ALL_RULES, fps: float | None = None, rules=RULES) -> list[Finding]:
    """Run the scene rules over a loaded :class:`~tweenkit.model.scene.Scene` (glTF or USD)."""
    ctx = SceneContext(scene, fps)
    found = []
    for rule in config.enabled(rules):
        if rule.scope == "scene":
            found += list(rule.check(ctx))
    return config.apply(found)


def check_scene(scene, rules=RULES, config: RuleConfig = ALL_RULES, fps: float | None = None) -> list[Finding]:
    """Every rule over a loaded scene: the document rules too when it is glTF. Findings in rule order."""
    found = []
    if scene.format == "gltf" and scene.document is not None:
        found, _ = check_document(scene.document, config, fps, rules)
    return found + scene_findings(scene, config, fps, rules)


def sort_findings(findings) -> list[Finding]:
    """Errors first, then warnings, then infos; rule order within a severity."""
    rank = {s: i for i, s in enumerate(SEVERITIES)}
    return sorted(findings, key=lambda f: rank.get(f.severity, len(rank)))


def describe_rules(config: RuleConfig = ALL_RULES) -> list[dict]:
    """Every rule as data: code, default severity, effective severity ("off" when disabled),
    scope, whether the code is the validator's, and the description."""
    return [{"code": r.code, "severity": r.severity, "effective": config.level(r.code) or "off",
             "scope": r.scope, "validator": r.validator, "description": r.description} for r in RULES]
