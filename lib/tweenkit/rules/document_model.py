"""The document model the document rules share: a glTF's samplers and channels as
numpy columns (:class:`DocumentContext`), screened before any per-item test."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

import numpy as np

from tweenkit.errors import InputError
from tweenkit.rules.data import (
    AccessorColumns,
    as_objects,
    code_column,
    equals,
    json_field,
    index_column,
)
from tweenkit.rules.framework import (
    GLTF_PATHS,
    INTERPOLATIONS,
    as_dict,
    as_index,
    as_list,
    format_of,
    known_format,
)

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
            self.interpolation in INTERPOLATIONS else None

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
PATH_CODE = {p: i for i, p in enumerate(GLTF_PATHS)}
ROTATION_CODE, WEIGHTS_CODE = PATH_CODE["rotation"], PATH_CODE["weights"]
_INTERP_CODE = {x: i for i, x in enumerate(INTERPOLATIONS)}


def _node_pointer(pointer: str):
    m = _NODE_POINTER.match(pointer)
    return (int(m.group(1)), m.group(2)) if m else (None, None)


def _target(ch: dict, where: str, n_nodes: int):
    """(node_ref, node, path, pointer, node_where, raw path) of a channel's target."""
    target = as_dict(ch.get("target"))
    path, pointer, node_ref, node_where = target.get("path"), None, target.get("node"), where + "/target/node"
    if path == "pointer":
        ext = as_dict(as_dict(target.get("extensions")).get("KHR_animation_pointer"))
        pointer = ext.get("pointer") if isinstance(ext.get("pointer"), str) else None
        node_ref, path = _node_pointer(pointer) if pointer else (None, None)
        node_where = where + "/target/extensions/KHR_animation_pointer/pointer"
    elif not (isinstance(path, str) and path in GLTF_PATHS):
        path = None
    n = as_index(node_ref)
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
        self.accessors = as_list(self.raw.get("accessors"))
        self.nodes = as_list(self.raw.get("nodes"))
        self.meshes = as_list(self.raw.get("meshes"))
        self.views = as_list(self.raw.get("bufferViews"))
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
        for ai, anim in enumerate(as_list(self.raw.get("animations"))):
            anim = as_dict(anim)
            name = anim.get("name")
            samplers = as_objects(as_list(anim.get("samplers")))[0]
            channels = as_objects(as_list(anim.get("channels")))[0]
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
        self.s_input = index_column(json_field(s_raw, "input"))
        self.s_output = index_column(json_field(s_raw, "output"))
        interp = json_field(s_raw, "interpolation", "LINEAR")
        self.s_known = code_column(interp, _INTERP_CODE) >= 0
        self.s_cubic = equals(interp, "CUBICSPLINE")

        # channels: global sampler (-1: none), target node (-1: none) and path code (-1: none)
        self.c_anim = np.repeat(np.arange(len(out)), n_c)
        self.c_sampler_ref = index_column(json_field(c_raw, "sampler"))
        own_n, own_first = n_s[self.c_anim], first_s[self.c_anim]
        self.c_sampler = np.where((self.c_sampler_ref >= 0) & (self.c_sampler_ref < own_n),
                                  own_first + np.minimum(self.c_sampler_ref, own_n), -1)
        targets = as_objects(json_field(c_raw, "target"))[0]
        paths = json_field(targets, "path")
        self.c_node_ref = index_column(json_field(targets, "node"))
        self.c_path = code_column(paths, PATH_CODE)
        self.c_pointer = equals(paths, "pointer")
        for h in np.flatnonzero(self.c_pointer).tolist():  # KHR_animation_pointer: rare, read one by one
            c = self.channel_at(h)
            self.c_node_ref[h] = index_column([c.node_ref])[0]
            self.c_path[h] = PATH_CODE.get(c.path, -1)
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
        i = as_index(i)
        if i is None or i >= len(self.accessors) or not isinstance(self.accessors[i], dict):
            return None
        return self.accessors[i]

    def count(self, i) -> int | None:
        c = as_dict(self.accessor(i)).get("count")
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
        i = as_index(i)
        if i in self._data:  # every rule asks again for the same accessors
            return self._data[i]
        self._data[i] = out = self._decode(i)
        return out

    def _decode(self, i) -> np.ndarray | None:
        if i is None or self.accessor(i) is None or not self.has_data(i) or i in self._failed:
            return None
        if not known_format(self.accessor(i)):
            self._failed[i] = InputError(self.file, f"/accessors/{i}", f"unknown accessor format {format_of(self.accessor(i))}")
            return None
        try:
            return self.doc.accessor(i, where=f"/accessors/{i}", float32=True)
        except InputError as exc:
            self._failed[i] = exc
            return None

    def explain(self, i) -> None:
        i = as_index(i)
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
        n = as_index(n)
        if n is not None and n < len(self.nodes):
            name = as_dict(self.nodes[n]).get("name")
            if isinstance(name, str) and name:
                return name
        return f"node_{n}"

    def morph_targets(self, n) -> int | None:
        """Morph target count of node ``n``'s mesh; None when it has no (resolvable) mesh."""
        node = as_dict(self.nodes[n]) if as_index(n) is not None and n < len(self.nodes) else {}
        m = as_index(node.get("mesh"))
        if m is None or m >= len(self.meshes):
            return None
        prims = as_list(as_dict(self.meshes[m]).get("primitives"))
        return max((len(as_list(as_dict(p).get("targets"))) for p in prims), default=0)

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
