""":class:`~tweenkit.model.scene.Scene` -> glTF 2.0 (``.glb``, or ``.gltf`` + ``.bin``).

The writer starts from the source document's own JSON, so everything that is
not animation data (nodes, meshes and their accessor data, skins, materials,
textures, images, cameras, extensions, extras, unknown properties) survives as
it was. Animation samplers of untouched channels keep their accessors; new
tracks get new accessors (float32, with exact min/max), all channels of an
animation sharing one time accessor. Accessors and bufferViews that only the
old animation data used are dropped. All binary data is gathered into one
buffer: the GLB chunk, or ``<name>.bin`` next to a ``.gltf``. External images
are embedded into a ``.glb`` or copied next to a ``.gltf``, so the output
opens on its own wherever it is written.
"""
from __future__ import annotations

import json
import struct
import urllib.parse
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.errors import InputError, OutputError, UsageError
from tweenkit.io.gltf import accessors as A
from tweenkit.io.compression import meshopt
from tweenkit.io.files.atomic import WriteResult, same_file, write_atomically
from tweenkit.io.gltf.document import CHUNK_BIN, CHUNK_JSON, GLB_MAGIC, GltfDocument
from tweenkit.io.gltf.model import gltf_from_dict
from tweenkit.io.gltf.write_check import check_writable
from tweenkit.io.compression.meshopt_write import FALLBACK_BUFFER, Passthrough
from tweenkit.io.files.placement import ImagePlacer
from tweenkit.io.files.resources import is_data_uri
from tweenkit.model.curves import STORED
from tweenkit.model.scene import Scene

#: Extensions whose references to accessors and bufferViews this writer knows
#: (and remaps), or that reference none. With any other extension in use the
#: writer drops nothing, so indices an unknown extension holds stay valid.
KNOWN_EXTENSIONS = {
    "KHR_animation_pointer", "KHR_lights_punctual", "KHR_materials_anisotropy",
    "KHR_materials_clearcoat", "KHR_materials_dispersion", "KHR_materials_emissive_strength",
    "KHR_materials_ior", "KHR_materials_iridescence", "KHR_materials_sheen",
    "KHR_materials_specular", "KHR_materials_transmission", "KHR_materials_unlit",
    "KHR_materials_variants", "KHR_materials_volume", "KHR_materials_pbrSpecularGlossiness",
    "KHR_mesh_quantization", "KHR_texture_basisu", "KHR_texture_transform", "KHR_xmp_json_ld",
    "KHR_node_visibility", "EXT_texture_webp", "EXT_texture_avif", "EXT_mesh_gpu_instancing",
    "KHR_draco_mesh_compression", "EXT_lights_image_based",
}
#: Extensions whose buffer references :mod:`tweenkit.io.compression.meshopt_write` remaps.
MESHOPT_EXTENSIONS = set(meshopt.EXTENSIONS)

MIME = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".webp": "image/webp",
        ".ktx2": "image/ktx2", ".avif": "image/avif"}
WIDTH_TYPE = {1: "SCALAR", 3: "VEC3", 4: "VEC4"}


def _clone(obj):
    """Copy of a JSON value (dicts, lists, scalars): copy.deepcopy without its memo, which JSON
    values (a tree, no cycles) do not need."""
    if isinstance(obj, dict):
        return {k: _clone(v) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_clone(v) for v in obj]
    return obj


#: Sampler keys a rebuilt sampler sets itself; any other key of the source sampler is kept.
SAMPLER_DATA = frozenset(("input", "output", "interpolation"))
#: Accessors reduced per block by :func:`_extremes`: ~256 KiB, so a block is still in
#: cache when it is transposed and reduced.
BLOCK_BYTES = 1 << 18
#: float32 -0.0 as bits.
NEG_ZERO_BITS = 0x80000000
F4 = np.dtype("<f4")


def _as_float32(arrays: list[np.ndarray]) -> list[np.ndarray]:
    """Each array as C-contiguous little-endian float32 (``same_kind`` casting, as the
    stacking it replaces did). The resampler's arrays already are: they are written
    as they are, by reference, so no 46 MB stacked copy is ever allocated."""
    return [v if v.dtype == F4 and v.flags.c_contiguous else
            np.ascontiguousarray(v.astype(F4, casting="same_kind")) for v in arrays]


def _extremes(arrays: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(min, max)`` over the keys of float32 arrays of one shape ``(keys, width)``, each
    ``(len(arrays), width)``, bit for bit what ``stacked.min(axis=1)`` and
    ``stacked.max(axis=1)`` give for ``stacked = np.stack(arrays)``.

    Cache-sized blocks of arrays are concatenated into one scratch buffer and reduced
    there. numpy reduces the middle axis with a 3- or 4-element inner loop, so the block
    is transposed first, making the keys contiguous for SIMD. Both reductions give the
    same value, except which zero wins a ±0 tie:
    a block with a zero extreme that holds a -0.0 is reduced again the old way, so the
    output stays byte-identical. Width 1 is contiguous already and reduced directly.
    NaN propagates either way.
    """
    keys, width = arrays[0].shape
    n = len(arrays)
    if width == 1:
        stacked = np.concatenate(arrays, axis=0).reshape(n, keys, width)
        return stacked.min(axis=1), stacked.max(axis=1)
    lo = np.empty((n, width), F4)
    hi = np.empty((n, width), F4)
    step = max(1, BLOCK_BYTES // (keys * width * F4.itemsize))
    scratch = np.empty((min(step, n), keys, width), F4)
    buf = np.empty((min(step, n), width, keys), F4)
    for a in range(0, n, step):
        b = min(n, a + step)
        block, t = scratch[:b - a], buf[:b - a]
        np.concatenate(arrays[a:b], axis=0, out=block.reshape((b - a) * keys, width))
        t[...] = block.transpose(0, 2, 1)
        t.min(axis=2, out=lo[a:b])
        t.max(axis=2, out=hi[a:b])
        if not (lo[a:b].all() and hi[a:b].all()) and (t.view("<u4") == NEG_ZERO_BITS).any():
            lo[a:b] = block.min(axis=1)
            hi[a:b] = block.max(axis=1)
    return lo, hi


class _Run:
    """New accessors of one shape, written back to back: their float32 values and exact
    min/max."""

    def __init__(self, members: list[int], arrays: list[np.ndarray]):
        self.members = members  # accessor positions in the builder, ascending
        self.arrays = _as_float32(arrays)  # each (count, width)
        self.count, self.width = self.arrays[0].shape
        self.each = self.count * self.width * F4.itemsize  # bytes per accessor
        self.nbytes = self.each * len(self.arrays)
        self.lo, self.hi = _extremes(self.arrays)  # (len(members), width) each

    def finite(self) -> bool:
        return bool(np.isfinite(self.lo).all() and np.isfinite(self.hi).all())


class _Builder:
    """Collects new accessors while animations are rebuilt; encodes them at the end.

    Encoding is batched: arrays of one shape form one run, their min/max taken
    for all of them at once, written back to back as 4-aligned views; their JSON
    is formatted a run at a time. A per-accessor loop's fixed cost is most of the
    write time for files with 10,000 channels.
    """

    def __init__(self, first_index: int):
        self.first = first_index
        self._pending: list[np.ndarray | None] = []   # None: a compressed accessor's place
        self._times: dict[bytes, int] = {}
        self._times_by_id: dict[int, tuple[np.ndarray, int]] = {}
        self._compressed_times: dict[bytes, int] = {}
        #: Position among the new accessors -> its compressed view (tracks with a
        #: :class:`~tweenkit.io.compression.meshopt_track.Stored`).
        self.compressed: dict = {}
        #: Position -> (bufferView, byteOffset) of a compressed accessor, once packed.
        self.compressed_refs: dict[int, tuple[int, int]] = {}
        self.runs: list[_Run] = []

    def __len__(self) -> int:
        return len(self._pending)

    def add(self, values: np.ndarray) -> int:
        """Index (in the source's accessor numbering, past its end) of a new FLOAT accessor."""
        values = values if values.ndim > 1 else values[:, None]
        WIDTH_TYPE[values.shape[1]]  # an unsupported width fails here, before anything else
        self._pending.append(values)
        return self.first + len(self._pending) - 1

    def times(self, t: np.ndarray) -> int:
        """One accessor per distinct time array (channels of an animation share theirs)."""
        hit = self._times_by_id.get(id(t))
        if hit is not None and hit[0] is t:
            return hit[1]
        key = np.ascontiguousarray(t, dtype="<f4").tobytes()
        if key not in self._times:
            self._times[key] = self.add(np.asarray(t)[:, None])
        self._times_by_id[id(t)] = (t, self._times[key])
        return self._times[key]

    def add_compressed(self, view) -> int:
        """Index of a new accessor over a new EXT_meshopt_compression bufferView."""
        self.compressed[len(self._pending)] = view
        self._pending.append(None)
        return self.first + len(self._pending) - 1

    def compressed_times(self, t: np.ndarray, view) -> int:
        """A compressed time accessor: ``view``, or one lossless view per distinct time array."""
        if view is not None:
            return self.add_compressed(view)
        key = np.ascontiguousarray(t, dtype="<f4").tobytes()
        if key not in self._compressed_times:
            from tweenkit.io.compression.meshopt_track import encode_times

            self._compressed_times[key] = self.add_compressed(encode_times(t))
        return self._compressed_times[key]

    def encode(self) -> list[_Run]:
        """Group the pending arrays into runs, one per shape in order of first use, and take
        their min/max; every accessor's data is a multiple of 4 bytes (float32)."""
        groups: dict[tuple, list[int]] = {}
        for i, v in enumerate(self._pending):
            if v is not None:
                groups.setdefault(v.shape, []).append(i)
        self.runs = [_Run(members, [self._pending[i] for i in members]) for members in groups.values()]
        return self.runs

    def finite(self) -> bool:
        return all(r.finite() for r in self.runs)

    def _compressed_accessor(self, i: int) -> dict:
        view_index, offset = self.compressed_refs[i]
        acc = self.compressed[i].accessor(view_index)
        if offset:
            acc["byteOffset"] = offset
        return acc

    def accessor_dicts(self, views: list[int]) -> list[dict]:
        """The new accessors as JSON objects (``views``: each run's first bufferView)."""
        out: list[dict] = [None] * len(self._pending)
        for i in self.compressed:
            out[i] = self._compressed_accessor(i)
        for run, first_view in zip(self.runs, views):
            count, width = run.count, run.width
            for n, i in enumerate(run.members):
                out[i] = {"componentType": A.FLOAT, "count": count, "type": WIDTH_TYPE[width],
                          "min": run.lo[n].tolist(), "max": run.hi[n].tolist(),
                          "bufferView": first_view + n}
        return out

    def accessor_json(self, views: list[int]) -> str:
        """:meth:`accessor_dicts` as compact JSON items joined by commas, exactly as
        ``json.dumps`` writes them (floats by ``repr``), formatted a run at a time.
        Only for finite min/max (see :meth:`finite`)."""
        out = np.empty(len(self._pending), dtype=object)
        enc = _encoder()
        for i in self.compressed:
            out[i] = enc(self._compressed_accessor(i))
        for run, first_view in zip(self.runs, views):
            n, count, width = len(run.members), run.count, run.width
            nums = ",".join(["%r"] * width)
            item = (f'{{"componentType":{A.FLOAT},"count":{count},"type":"{WIDTH_TYPE[width]}",'
                    f'"min":[{nums}],"max":[{nums}],"bufferView":%d}}\n')
            # %r of a Python float is float.__repr__, what json writes; %d of a float64
            # view index (< 2**53) prints the integer.
            args = np.empty((n, 2 * width + 1), np.float64)
            args[:, :width] = run.lo
            args[:, width:2 * width] = run.hi
            args[:, -1] = np.arange(first_view, first_view + n)
            text = (item * n) % tuple(args.ravel().tolist())
            out[run.members] = text.split("\n")[:-1]
        return ",".join(out.tolist())


def _output_elements(track, path: str) -> np.ndarray:
    """Sampler output elements ``(count, width)``: CUBICSPLINE interleaves
    in-tangent, value, out-tangent per key; weights are one scalar per target.
    (Otherwise they are the values themselves, ``(count, width)`` already.)"""
    if track.interpolation == "CUBICSPLINE":
        v = np.stack([track.in_tangents, track.values, track.out_tangents], axis=1)
    else:
        v = track.values[:, None, :]
    return v.reshape(-1, 1 if path == "weights" else v.shape[-1])


class _Rebuilt:
    """The rebuilt animations JSON, and which of its samplers are new and which copied."""

    def __init__(self):
        self.animations: list[dict] = []
        self.fresh: list[dict] = []    # samplers referencing the builder's new accessors
        self.reused: list[dict] = []   # samplers copied from the source, old accessors


def _rebuild_animations(scene: Scene, doc: GltfDocument, d: dict, builder: _Builder) -> _Rebuilt:
    """Animations JSON for ``scene``: channels in source order, untouched tracks with their
    own samplers, new tracks with new samplers and accessors; an animation left without
    channels is dropped.

    JSON taken from the source is copied one level deep where a key changes (a channel
    whose sampler index stays the same is the source's own object); nested values stay
    shared and are never written to. The channel loop runs once per channel (10,000 in a big
    file), so it does as little per channel as it can.
    """
    src_anims = d.get("animations") or []
    done = _Rebuilt()
    for anim in scene.animations:
        src = src_anims[anim.index] if 0 <= anim.index < len(src_anims) else {}
        new = _rebuild_animation(anim, src, doc.original_tracks, builder, done)
        if new["channels"]:
            done.animations.append(new)
    return done


def _rebuild_animation(anim, src: dict, original: dict, builder: _Builder, done: _Rebuilt) -> dict:
    """One animation's JSON from its source object ``src`` ({} when it has none): the source's
    other keys, its channels and samplers rebuilt (samplers recorded in ``done``)."""
    src_channels = src.get("channels") or []
    src_samplers = src.get("samplers") or []
    new = {k: v for k, v in src.items() if k not in ("channels", "samplers")}
    if anim.name and "name" not in new:
        new["name"] = anim.name
    samplers: list[dict] = []
    reuse: dict[int, int] = {}
    keys: list[int] = []         # source channel index of each channel, for the order
    channels: list[dict] = []

    def reuse_sampler(si: int) -> int:
        if si not in reuse:
            reuse[si] = len(samplers)
            samplers.append(dict(src_samplers[si]))
            done.reused.append(samplers[-1])
        return reuse[si]

    aindex, n_src, n_smp = anim.index, len(src_channels), len(src_samplers)
    for ch in anim.channels:
        source = ch.source
        ci = source.get("channel")
        track = ch.track
        if original.get((aindex, ci)) is track:
            sampler = reuse_sampler(source["sampler"])
        else:
            si = source.get("sampler")
            sj = _new_sampler(ch, src_samplers[si] if si is not None and si < n_smp else {}, builder)
            sampler = len(samplers)
            samplers.append(sj)
            done.fresh.append(sj)
        if ci is not None and ci < n_src:
            channels.append(_with_sampler(src_channels[ci], sampler))
        else:
            target = ({"path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": ch.pointer}}}
                      if ch.pointer else {"node": ch.node, "path": ch.path})
            channels.append({"target": target, "sampler": sampler})
        keys.append(ci if ci is not None else 1 << 30)
    for p in anim.passthrough:
        channels.append(_with_sampler(src_channels[p.source["channel"]], reuse_sampler(p.source["sampler"])))
        keys.append(p.source["channel"])
    if any(a > b for a, b in zip(keys, keys[1:])):  # stable, as sorting (key, channel) pairs
        channels = [channels[i] for i in sorted(range(len(keys)), key=keys.__getitem__)]
    new["channels"] = channels
    new["samplers"] = samplers
    return new


def _new_sampler(ch, ssrc: dict, builder: _Builder) -> dict:
    """A sampler for a new track: new time and output accessors (float32, or compressed for
    a track with a :class:`~tweenkit.io.compression.meshopt_track.Stored`), the source
    sampler's other keys (``ssrc``) kept."""
    track = ch.track
    stored = None
    if track.meta and STORED in track.meta:   # the encoder is imported only for stored tracks
        from tweenkit.io.compression.meshopt_track import stored as stored_of

        stored = stored_of(track)
    if stored is not None:
        input, output = builder.compressed_times(track.times, stored.times), builder.add_compressed(stored.output)
    else:
        values = track.values if track.interpolation != "CUBICSPLINE" and ch.path != "weights" \
            and track.values.ndim == 2 else _output_elements(track, ch.path)
        input, output = builder.times(track.times), builder.add(values)
    if ssrc.keys() <= SAMPLER_DATA:  # nothing else of the source sampler to keep
        return {"input": input, "output": output, "interpolation": track.interpolation}
    sj = {k: v for k, v in ssrc.items() if k not in SAMPLER_DATA}
    sj["input"] = input
    sj["output"] = output
    sj["interpolation"] = track.interpolation
    return sj


def _with_sampler(cj: dict, sampler: int) -> dict:
    """A source channel pointing at ``sampler``: itself when it already does, else a copy."""
    old = cj.get("sampler")
    if type(old) is int and old == sampler:
        return cj
    cj = dict(cj)
    cj["sampler"] = sampler
    return cj


def _anim_refs(animations) -> set[int]:
    """Accessors the animations' samplers reference."""
    return _sampler_refs([s for anim in animations or [] for s in anim.get("samplers") or []])


def _sampler_refs(samplers: list[dict]) -> set[int]:
    """The integers (bools too, as ``isinstance`` counts them) under input and output."""
    vals = [s.get("input") for s in samplers] + [s.get("output") for s in samplers]
    if set(map(type, vals)) <= {int, bool}:
        return set(vals)
    return {v for v in vals if isinstance(v, int)}


def _accessor_refs(d: dict) -> set[int]:
    """Accessors referenced by meshes, skins and instanced nodes."""
    refs: set[int] = set()
    for mesh in d.get("meshes") or []:
        for prim in mesh.get("primitives") or []:
            refs.update(v for v in (prim.get("attributes") or {}).values() if isinstance(v, int))
            if isinstance(prim.get("indices"), int):
                refs.add(prim["indices"])
            for tgt in prim.get("targets") or []:
                refs.update(v for v in tgt.values() if isinstance(v, int))
    for skin in d.get("skins") or []:
        if isinstance(skin.get("inverseBindMatrices"), int):
            refs.add(skin["inverseBindMatrices"])
    for node in d.get("nodes") or []:
        if "extensions" in node:
            inst = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing") or {}
            refs.update(v for v in (inst.get("attributes") or {}).values() if isinstance(v, int))
    return refs


def _remap_accessors(d: dict, m: dict[int, int], samplers: list[dict]) -> None:
    """Renumber the accessor references of meshes, skins, instanced nodes and ``samplers``
    through ``m``."""
    def r(v):
        return m[v] if isinstance(v, int) and v in m else v

    for mesh in d.get("meshes") or []:
        for prim in mesh.get("primitives") or []:
            attrs = prim.get("attributes") or {}
            for k in attrs:
                attrs[k] = r(attrs[k])
            if "indices" in prim:
                prim["indices"] = r(prim["indices"])
            for tgt in prim.get("targets") or []:
                for k in tgt:
                    tgt[k] = r(tgt[k])
    for skin in d.get("skins") or []:
        if "inverseBindMatrices" in skin:
            skin["inverseBindMatrices"] = r(skin["inverseBindMatrices"])
    for node in d.get("nodes") or []:
        if "extensions" in node:
            inst = (node.get("extensions") or {}).get("EXT_mesh_gpu_instancing") or {}
            attrs = inst.get("attributes") or {}
            for k in attrs:
                attrs[k] = r(attrs[k])
    for s in samplers:
        for k in ("input", "output"):
            if k in s:
                s[k] = r(s[k])


def _view_sites(d: dict):
    """Yield (container, key) for every known bufferView reference."""
    for acc in d.get("accessors") or []:
        if "bufferView" in acc:
            yield acc, "bufferView"
        sp = acc.get("sparse")
        if sp:
            for part in ("indices", "values"):
                if part in sp:
                    yield sp[part], "bufferView"
    for img in d.get("images") or []:
        if "bufferView" in img:
            yield img, "bufferView"
    for mesh in d.get("meshes") or []:
        for prim in mesh.get("primitives") or []:
            draco = (prim.get("extensions") or {}).get("KHR_draco_mesh_compression")
            if draco and "bufferView" in draco:
                yield draco, "bufferView"


def _pad(blob: bytearray, residue: int = 0) -> None:
    while len(blob) % 4 != residue % 4:
        blob.append(0)


def _data_uri_mime(uri: str) -> str | None:
    """The media type of a ``data:`` URI (``data:image/png;base64,...`` -> ``image/png``)."""
    head = uri[5:uri.find(",")] if "," in uri else ""
    mime = head.split(";", 1)[0].strip().lower()
    return mime if mime.startswith("image/") else None


def _encoder():
    """The one JSON encoding of this writer: compact, UTF-8, no NaN or infinity."""
    return json.JSONEncoder(separators=(",", ":"), ensure_ascii=False, allow_nan=False).encode


def _dumps(d: dict, literal: dict) -> list[bytes]:
    """``json.dumps(d).encode()`` with :func:`_encoder`'s settings, as a list of pieces to
    be written in order, where the array under each key of ``literal`` is given instead
    by a function returning its items as JSON texts (each a comma-joined run of items, or
    empty): the same bytes, without building and walking tens of thousands of small
    objects, nor joining megabytes of text only to copy it again. Keys are encoded in
    order, so the first value that cannot be written is the one reported, as with one
    ``json.dumps``; so is the first character UTF-8 cannot take (a lone surrogate)."""
    enc = _encoder()
    out = ["{"]
    for k, v in d.items():
        if len(out) > 1:
            out.append(",")
        out.append(enc(k) + ":")
        if k in literal:
            items = [p for p in literal[k]() if p]
            out += ["[", *[x for i, p in enumerate(items) for x in ((",", p) if i else (p,))], "]"]
        else:
            out.append(enc(v))
    out.append("}")
    try:
        return [p.encode() for p in out]
    except UnicodeEncodeError:
        return ["".join(out).encode()]  # raises again, the position counted in the whole text


def _new_views(runs: list[_Run], first_offset: int) -> tuple[list[int], str, int]:
    """BufferViews for the runs packed from ``first_offset`` on, one per accessor:
    (each run's first view position among them, their JSON items, end offset)."""
    firsts, offsets, lengths = [], [], []
    offset, count = first_offset, 0
    for run in runs:
        n = len(run.members)
        firsts.append(count)
        offsets.append(offset + run.each * np.arange(n, dtype=np.int64))
        lengths.append(np.full(n, run.each, dtype=np.int64))
        offset += run.nbytes
        count += n
    if not count:
        return firsts, "", offset
    args = np.stack([np.concatenate(offsets), np.concatenate(lengths)], axis=1).ravel().tolist()
    text = ('{"buffer":0,"byteOffset":%d,"byteLength":%d},' * count) % tuple(args)
    return firsts, text[:-1], offset


@dataclass
class _Packed:
    """The one output buffer as the passes fill it: its bytes so far and their bufferViews
    (kept source views, then embedded images), and the meshopt pass-through that places and
    remaps compressed views."""
    blob: bytearray
    views: list[dict]
    passthrough: Passthrough


@dataclass
class _NewData:
    """The new accessors packed behind the kept views: their runs, each run's first bufferView,
    the views' JSON items, the buffer's pieces in order (bytes-like) and its length in bytes."""
    runs: list[_Run]
    first_views: list[int]
    views_text: str
    parts: list
    blob_length: int


def build(scene: Scene, path: Path) -> tuple[list[tuple[Path, bytes | Path]], WriteResult]:
    """Compute the output files for ``scene`` at ``path`` without writing anything."""
    doc = scene.document
    if not isinstance(doc, GltfDocument):
        raise UsageError(f"{path}: writing a {scene.format} scene as glTF needs a glTF source; "
                         "`tweenkit convert` converts USD to glTF")
    check_writable(doc)
    glb = path.suffix.lower() == ".glb"
    result = WriteResult()
    d = _working_copy(doc)
    unknown = sorted(set(d.get("extensionsUsed") or []) - KNOWN_EXTENSIONS - MESHOPT_EXTENSIONS)
    builder = _Builder(len(d.get("accessors") or []))
    anim_refs_before = _anim_refs(d.get("animations"))
    rebuilt = _rebuild_animations(scene, doc, d, builder)
    d["animations"] = rebuilt.animations
    if not d["animations"]:
        del d["animations"]
    dropped_views = _drop_accessors(d, builder, rebuilt, anim_refs_before, unknown, result)
    packed = _copy_views(doc, d, _drop_views(d, dropped_views))
    bin_path = _bin_path(doc, path)
    files = _place_images(doc, d, path, glb, bin_path, packed, result)
    new = _pack_new(d, builder, packed)
    _buffer_json(d, path, glb, bin_path, new, files)
    packed.passthrough.finish(d)
    text = _json_text(d, path, builder, packed.views, new)
    files.append((path, _glb(text, new.parts, new.blob_length) if glb else text))
    return files, result


def _working_copy(doc: GltfDocument) -> dict:
    """The source's JSON, copied only where this writer changes it; the rest is shared with
    the source, read-only."""
    d = dict(doc.raw)
    for key in ("meshes", "skins", "images"):
        if key in d:
            d[key] = _clone(d[key])
    if "nodes" in d:  # only instancing extensions are remapped
        d["nodes"] = [_clone(n) if "extensions" in n else n for n in d["nodes"]]
    return d


def _drop_accessors(d: dict, builder: _Builder, rebuilt: _Rebuilt, anim_refs_before: set[int],
                    unknown: list[str], result: WriteResult) -> set:
    """Drop the old accessors that only the replaced animation data used (none when an
    unknown extension may hold indices), renumber the references to the kept ones, and put
    the new accessors after them. Returns the bufferViews the dropped accessors used.

    New samplers reference only new accessors, so they play no part in what is dropped."""
    old_accessors = d.get("accessors") or []
    if unknown:
        drop = set()
        result.notes.append(f"extensions {', '.join(unknown)} are not known to tweenkit; "
                            "old animation accessors were kept so their indices stay valid")
    else:
        drop = anim_refs_before - _accessor_refs(d) - _sampler_refs(rebuilt.reused)
    keep = [i for i in range(len(old_accessors)) if i not in drop] if drop else range(len(old_accessors))
    _remap_accessors(d, {old: new for new, old in enumerate(keep)}, rebuilt.reused)
    shift = len(keep) - builder.first  # new accessors follow the kept ones
    if shift:
        for s in rebuilt.fresh:
            s["input"] += shift
            s["output"] += shift
    dropped = [old_accessors[i] for i in drop]
    dropped_views = {acc.get("bufferView") for acc in dropped}
    for acc in dropped:
        sp = acc.get("sparse") or {}
        if sp:
            for part in ("indices", "values"):
                dropped_views.add((sp.get(part) or {}).get("bufferView"))
    d["accessors"] = [_clone(old_accessors[i]) if "sparse" in old_accessors[i] else dict(old_accessors[i])
                      for i in keep]
    if not d["accessors"] and not len(builder):
        del d["accessors"]
    return dropped_views


def _drop_views(d: dict, dropped_views: set) -> list[int]:
    """Drop the bufferViews only dropped accessors used and renumber every reference to the
    others. Returns the kept views' source indices, in order."""
    still = {c[k] for c, k in _view_sites(d)}
    vdrop = {v for v in dropped_views if isinstance(v, int) and v not in still}
    vkeep = [i for i in range(len(d.get("bufferViews") or [])) if i not in vdrop]
    vmap = {old: new for new, old in enumerate(vkeep)}
    for c, k in _view_sites(d):
        if isinstance(c[k], int) and c[k] in vmap:
            c[k] = vmap[c[k]]
    return vkeep


def _copy_views(doc: GltfDocument, d: dict, vkeep: list[int]) -> _Packed:
    """The kept bufferViews' bytes copied into one buffer (each at its source offset's
    residue mod 4, so its data keeps the alignment it had); meshopt views are placed by the
    pass-through."""
    old_views = d.get("bufferViews") or []
    packed = _Packed(bytearray(), [], Passthrough(doc))
    blob = packed.blob

    def place(chunk, residue: int = 0) -> int:
        _pad(blob, residue)
        blob.extend(chunk)
        return len(blob) - len(chunk)

    for i in vkeep:
        v = dict(old_views[i])
        if packed.passthrough.view(i, v, place):
            packed.views.append(v)
            continue
        start = int(v.get("byteOffset", 0))
        data = doc.buffer(v.get("buffer"), where=f"/bufferViews/{i}/buffer")
        end = start + int(v["byteLength"])
        if end > len(data):  # the reader's refusal, for data only copied, never decoded
            raise InputError(doc.path, f"/bufferViews/{i}", f"bufferView runs past the end of buffer "
                                                           f"{v.get('buffer')} ({end} > {len(data)} bytes)")
        chunk = data[start:end]
        _pad(blob, start)
        v["buffer"], v["byteOffset"] = 0, len(blob)
        blob.extend(chunk)
        packed.views.append(v)
    return packed


def _place_images(doc: GltfDocument, d: dict, path: Path, glb: bool, bin_path: Path, packed: _Packed,
                  result: WriteResult) -> list[tuple[Path, bytes | Path]]:
    """External images (and, in a ``.glb``, data-URI images) embedded into the buffer of a
    ``.glb``, or copied next to a ``.gltf``. Returns the image files to write."""
    files: list[tuple[Path, bytes | Path]] = []
    placer = None if glb else ImagePlacer(path.parent, reserved=(path, bin_path))
    moved = 0
    for ii, img in enumerate(d.get("images") or []):
        uri = img.get("uri")
        if not isinstance(uri, str) or not uri or (is_data_uri(uri) and not glb):
            continue
        where = f"/images/{ii}/uri"
        data = doc.resource(uri, where=where)
        if glb:
            # A data URI in a .glb's JSON is legal but a third larger, and the validator warns
            # (DATA_URI_GLB): its bytes go into the binary chunk like a file's.
            mime = _data_uri_mime(uri) if is_data_uri(uri) else MIME.get(doc.resource_path(uri, where).suffix.lower())
            moved += is_data_uri(uri)
            _pad(packed.blob)
            packed.views.append({"buffer": 0, "byteOffset": len(packed.blob), "byteLength": len(data)})
            packed.blob.extend(data)
            del img["uri"]
            img["bufferView"] = len(packed.views) - 1
            img.setdefault("mimeType", mime or "image/png")
        else:
            src = doc.resource_path(uri, where)
            img["uri"], dest = placer.place(uri, src, data)
            if dest is not None:
                files.append((dest, data))
    if moved:
        result.notes.append(f"repaired {moved} data-URI image(s) going into a .glb (moved into its binary chunk)")
    return files


def _pack_new(d: dict, builder: _Builder, packed: _Packed) -> _NewData:
    """The new accessors' data: 4-aligned views packed behind the kept ones, one run per shape."""
    _pad(packed.blob)
    runs = builder.encode()
    firsts, views_text, blob_length = _new_views(runs, len(packed.blob))
    first_views = [len(packed.views) + f for f in firsts]
    parts = [packed.blob, *(v for run in runs for v in run.arrays)]  # bytes-like, written in order
    if builder.compressed:
        first = len(packed.views) + sum(len(r.members) for r in runs)
        blob_length = _pack_compressed(builder, first, blob_length, parts, packed.passthrough, views := [])
        views_text = ",".join(filter(None, [views_text, _encoder()(views)[1:-1]]))
    if packed.views or runs or builder.compressed:
        d["bufferViews"] = packed.views
    else:
        d.pop("bufferViews", None)
    return _NewData(runs, first_views, views_text, parts, blob_length)


def _pack_compressed(builder: _Builder, first_view: int, offset: int, parts: list, passthrough: Passthrough,
                     views: list) -> int:
    """New compressed accessors, one bufferView per kind (:func:`meshopt_track.pack`, views
    numbered from ``first_view``): each stream appended to ``parts`` (the data buffer, from
    ``offset`` on) at a 4-byte boundary, each parent bufferView placed in the fallback
    placeholder buffer behind the source's compressed views (the pass-through's), so the
    extension is required, as a placeholder needs. Their JSON goes to ``views`` and the
    accessors' places to ``builder.compressed_refs``; returns the data buffer's new length."""
    from tweenkit.io.compression import meshopt_track

    lead = bytes(-offset % 4)   # so ``offset`` and each stream after it are 4-aligned
    offset += len(lead)
    layout = meshopt_track.Layout(bytearray(), fallback=FALLBACK_BUFFER, base=offset,
                                  fallback_start=passthrough.fallback_length)
    positions = list(builder.compressed)
    for packed, members in meshopt_track.pack(list(builder.compressed.values())):
        for m, start in zip(members, packed.starts):
            builder.compressed_refs[positions[m]] = (first_view + len(views), start * packed.stride)
        views.append(layout.add(packed))
    _pad(layout.data)
    parts += [lead, layout.data]
    passthrough.fallback_length = layout.fallback_length
    passthrough.names.add(meshopt_track.EXTENSION)
    passthrough.placeholder_names.add(meshopt_track.EXTENSION)
    return offset + len(layout.data)


def _buffer_json(d: dict, path: Path, glb: bool, bin_path: Path, new: _NewData,
                 files: list[tuple[Path, bytes | Path]]) -> None:
    """The one buffer (keeping the source's first buffer's name and extras); a ``.gltf``'s
    goes first among ``files``, as ``bin_path``."""
    src_buffers = d.get("buffers") or []
    if not new.blob_length:
        d.pop("buffers", None)
        return
    buf = {k: v for k, v in (src_buffers[0].items() if src_buffers else []) if k in ("name", "extras")}
    buf["byteLength"] = new.blob_length
    if not glb:
        buf["uri"] = urllib.parse.quote(bin_path.relative_to(path.parent).as_posix())
        files.insert(0, (bin_path, new.parts))
    d["buffers"] = [buf]


def _json_text(d: dict, path: Path, builder: _Builder, views: list[dict], new: _NewData) -> list[bytes]:
    """The document's JSON as pieces of UTF-8 (:func:`_dumps`), the new accessors and views
    formatted a run at a time; OutputError for what JSON cannot hold."""
    try:
        if builder.finite():
            enc = _encoder()
            literal = {"accessors": lambda: [enc(d["accessors"])[1:-1],
                                             builder.accessor_json(new.first_views)],
                       "bufferViews": lambda: [enc(views)[1:-1], new.views_text]} if len(builder) else {}
            return _dumps(d, literal)
        if len(builder):  # let json name the bad number, as for any other
            d["accessors"] = d["accessors"] + builder.accessor_dicts(new.first_views)
        return _dumps(d, {})
    except ValueError as exc:  # UnicodeEncodeError included
        raise OutputError(f"{path}: cannot write: {exc}") from None


def _bin_path(doc: GltfDocument, path: Path) -> Path:
    """Where a ``.gltf`` output's buffer goes: ``<name>.bin`` beside it; when it replaces its
    source (``overwrite_inputs``), the file of the source's first external buffer, if that lies
    in the output's folder or below, so no old ``.bin`` is left behind unreferenced."""
    default = path.with_suffix(".bin")
    if not same_file(path, doc.path):
        return default
    for i, buf in enumerate(doc.raw.get("buffers") or []):
        uri = buf.get("uri") if isinstance(buf, dict) else None
        if isinstance(uri, str) and uri and not is_data_uri(uri):
            src = doc.resource_path(uri, f"/buffers/{i}/uri")
            try:
                return path.parent / src.relative_to(path.parent.resolve())
            except ValueError:
                return default
    return default


def _glb(text: list[bytes], parts: list, blob_length: int) -> list:
    """The pieces of a ``.glb``: header, the JSON chunk (``text``, space-padded) and, when
    ``blob_length``, the BIN chunk (``parts``, bytes-like, zero-padded)."""
    size = sum(len(t) for t in text)
    pad = b" " * (-size % 4)
    pieces = [struct.pack("<II", size + len(pad), CHUNK_JSON), *text, pad]
    if blob_length:
        zeros = b"\0" * (-blob_length % 4)
        pieces += [struct.pack("<II", blob_length + len(zeros), CHUNK_BIN), *parts, zeros]
    total = 12 + 8 + size + len(pad) + (8 + blob_length + len(zeros) if blob_length else 0)
    return [struct.pack("<III", GLB_MAGIC, 2, total), *pieces]


def write_document(gltf: dict, blob: bytes, path) -> list[Path]:
    """Write a new glTF document atomically: ``gltf`` (its JSON, whose one buffer, when it
    has one, is ``blob``) as a ``.glb``, or as a ``.gltf`` with ``<name>.bin`` beside it
    (the buffer's ``uri`` is set here). Encoded as every glTF tweenkit writes
    (:func:`_encoder`); ``gltf`` is not changed. Returns the files written."""
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise UsageError(f"{path}: output must end in .glb or .gltf")
    d = dict(gltf)
    files: list[tuple[Path, bytes | list]] = []
    if path.suffix.lower() != ".glb" and blob:
        bin_path = path.with_suffix(".bin")
        d["buffers"] = [dict(d["buffers"][0], uri=urllib.parse.quote(bin_path.name))]
        files.append((bin_path, blob))
    try:
        text = _dumps(d, {})
    except ValueError as exc:  # UnicodeEncodeError included
        raise OutputError(f"{path}: cannot write: {exc}") from None
    files.append((path, _glb(text, [blob], len(blob)) if path.suffix.lower() == ".glb" else text))
    return write_atomically(files, root=path.parent)


def write(scene: Scene, path, *, overwrite_inputs: bool = False) -> WriteResult:
    """Write ``scene`` to ``path`` (``.glb`` or ``.gltf``) atomically.

    Refuses to replace any file the source document reads (the glTF itself,
    its buffers, its images) unless ``overwrite_inputs`` is set.
    """
    path = Path(path)
    if path.suffix.lower() not in (".glb", ".gltf"):
        raise UsageError(f"{path}: output must end in .glb or .gltf")
    files, result = build(scene, path)
    doc = scene.document
    sources = [doc.path] + [doc.resource_path(obj["uri"], f"/{kind}/{i}/uri")
                            for kind in ("buffers", "images") for i, obj in enumerate(doc.raw.get(kind) or [])
                            if isinstance(obj, dict) and isinstance(obj.get("uri"), str) and not is_data_uri(obj["uri"])]
    result.files = write_atomically(files, root=path.parent, sources=sources,
                                    replace=sources if overwrite_inputs else ())
    return result


def as_gltf2(scene: Scene):
    """``scene`` as a ``pygltflib.GLTF2``: exactly the ``.glb`` :func:`write` would write,
    parsed back (the JSON chunk as pygltflib's objects, the BIN chunk as its binary blob,
    as ``GLTF2.load_from_bytes`` gives them, without dataclasses_json's cost).

    So ``from_gltf2(as_gltf2(scene))`` reads back the document the ``.glb`` holds, and
    ``as_gltf2(scene).save("x.glb")`` writes it with pygltflib's serializer (which adds
    pygltflib's defaults, e.g. ``"mode": 4``, and replaces ``asset`` with its own unless
    given ``save(path, asset=gltf.asset)``). External
    images are embedded, as in any ``.glb``. Nothing is written to disk."""

    path = Path("<GLTF2>.glb")
    files, _ = build(scene, path)
    ((_, pieces),) = files  # a .glb is one file: images are embedded
    glb = b"".join(pieces)
    length, = struct.unpack_from("<I", glb, 12)
    text = glb[20:20 + length]
    blob = None
    if len(glb) > 20 + length:
        blob_length, = struct.unpack_from("<I", glb, 20 + length)
        blob = glb[28 + length:28 + length + blob_length]
    return gltf_from_dict(json.loads(text), blob)
