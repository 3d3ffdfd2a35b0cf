"""A .glb's animation bytes, counted from its JSON chunk, and its meshopt views decoded by
meshoptimizer's own decoder into a plain .glb (for bench_compact.py).

Independent of tweenkit's reader on purpose: the bench judges tweenkit's output with it.

**Animation bytes** are the bytes of the bufferViews that animation samplers' accessors
(input and output) use: for a view with ``EXT_meshopt_compression`` (or
``KHR_meshopt_compression``) its compressed length (the extension's ``byteLength``), else the
view's ``byteLength``. Each view is counted once. They are broken down by what the accessors
are used for: ``times`` (sampler inputs), ``rotations``, ``translations``, ``scales``,
``weights`` (outputs, by their channels' target path; ``other`` for a sampler no channel
uses). A view that holds accessors of several kinds is split **proportionally** to the
bytes each accessor spans in it (count x element size); an accessor used for two kinds is
attributed to the first use found (inputs before outputs, animations and samplers in order).
``container`` is the compact JSON of the animations, their accessors and their views: what
describing the animation costs in the JSON chunk (not part of the animation bytes).
"""
from __future__ import annotations

import json
import struct
from pathlib import Path

MESHOPT = ("EXT_meshopt_compression", "KHR_meshopt_compression")
KINDS = ("times", "rotations", "translations", "scales", "weights", "other")
_PATH_KIND = {"rotation": "rotations", "translation": "translations", "scale": "scales", "weights": "weights"}
_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def read_glb(path: Path) -> tuple[dict, bytes]:
    """(JSON document, BIN chunk) of a .glb (the BIN chunk is b"" when there is none)."""
    b = Path(path).read_bytes()
    magic, _, total = struct.unpack_from("<4sII", b, 0)
    if magic != b"glTF":
        raise ValueError(f"{path}: not a .glb")
    n, kind = struct.unpack_from("<I4s", b, 12)
    if kind != b"JSON":
        raise ValueError(f"{path}: the first chunk is not JSON")
    doc = json.loads(b[20:20 + n])
    rest = 20 + n
    blob = b""
    if rest + 8 <= total:
        m, kind = struct.unpack_from("<I4s", b, rest)
        if kind == b"BIN\x00":
            blob = b[rest + 8:rest + 8 + m]
    return doc, blob


def meshopt_ext(view: dict) -> dict | None:
    """The view's meshopt extension object, or None."""
    ext = view.get("extensions") or {}
    for name in MESHOPT:
        if name in ext:
            return ext[name]
    return None


def _accessor_kinds(doc: dict) -> dict[int, str]:
    """accessor index -> kind, the first use found (inputs of all samplers first)."""
    kinds: dict[int, str] = {}
    for anim in doc.get("animations", []):
        for s in anim.get("samplers", []):
            kinds.setdefault(s["input"], "times")
    for anim in doc.get("animations", []):
        path_of = {}
        for ch in anim.get("channels", []):
            path_of.setdefault(ch["sampler"], ch.get("target", {}).get("path"))
        for i, s in enumerate(anim.get("samplers", [])):
            kinds.setdefault(s["output"], _PATH_KIND.get(path_of.get(i), "other"))
    return kinds


def animation_bytes(doc: dict) -> dict[str, float]:
    """The animation bytes of a glTF document: ``total``, one entry per kind of :data:`KINDS`
    and ``container`` (see the module docstring). Kinds are floats (proportional splits);
    ``total`` is the exact integer sum over the views."""
    kinds = _accessor_kinds(doc)
    accessors = doc.get("accessors", [])
    views = doc.get("bufferViews", [])
    spans: dict[int, list[tuple[str, int]]] = {}
    for a, kind in kinds.items():
        acc = accessors[a]
        if "bufferView" not in acc:
            continue  # all zeros (or sparse only): no view bytes
        size = acc["count"] * _COMPONENT_BYTES[acc["componentType"]] * _TYPE_WIDTH[acc["type"]]
        spans.setdefault(acc["bufferView"], []).append((kind, size))
    out = dict.fromkeys(KINDS, 0.0)
    total = 0
    for v, parts in spans.items():
        ext = meshopt_ext(views[v])
        length = (ext or views[v])["byteLength"]
        total += length
        whole = sum(size for _, size in parts) or 1
        for kind, size in parts:
            out[kind] += length * size / whole
    described = {"animations": doc.get("animations", []),
                 "accessors": [accessors[a] for a in sorted(kinds)],
                 "bufferViews": [views[v] for v in sorted(spans)]}
    out["container"] = float(len(json.dumps(described, separators=(",", ":"))))
    out["total"] = total
    return out


def rotation_keys(doc: dict) -> int:
    """Rotation keys: the input counts of the samplers that rotation channels use (each sampler once)."""
    n = 0
    for anim in doc.get("animations", []):
        used = {ch["sampler"] for ch in anim.get("channels", []) if ch.get("target", {}).get("path") == "rotation"}
        n += sum(doc["accessors"][anim["samplers"][s]["input"]]["count"] for s in used)
    return n


def key_rate(doc: dict, blob: bytes) -> float:
    """The source's key rate in keys per second: the median over samplers of (keys - 1) / span,
    from the float input accessors (a bake at 24 fps gives 24)."""
    import numpy as np

    rates = []
    for anim in doc.get("animations", []):
        for s in anim.get("samplers", []):
            acc = doc["accessors"][s["input"]]
            if acc["count"] < 2 or acc.get("componentType") != 5126 or "bufferView" not in acc:
                continue
            view = doc["bufferViews"][acc["bufferView"]]
            if meshopt_ext(view) is not None or view.get("buffer", 0) != 0:
                continue
            start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
            t = np.frombuffer(blob, "<f4", acc["count"], start)
            if t[-1] > t[0]:
                rates.append((acc["count"] - 1) / float(t[-1] - t[0]))
    if not rates:
        raise ValueError("no animation with two or more keys")
    return float(np.median(rates))


def _align(n: int, to: int = 16) -> int:
    return (n + to - 1) // to * to


def write_glb(path: Path, doc: dict, blob: bytes) -> None:
    """A .glb of ``doc`` and its BIN chunk (padded as the spec asks: JSON with spaces, BIN with zeros)."""
    js = json.dumps(doc, separators=(",", ":")).encode()
    js += b" " * (-len(js) % 4)
    blob = blob + b"\0" * (-len(blob) % 4)
    chunks = struct.pack("<I4s", len(js), b"JSON") + js
    if blob:
        chunks += struct.pack("<I4s", len(blob), b"BIN\x00") + blob
    Path(path).write_bytes(struct.pack("<4sII", b"glTF", 2, 12 + len(chunks)) + chunks)


def decode_to_plain(src: Path, out: Path, oracle) -> int:
    """Write ``out``: ``src`` with every meshopt view decoded by ``oracle`` (a callable taking
    tests/validator/meshopt.mjs's jobs, as ``helpers.meshopt_oracle``) and stored uncompressed
    in one buffer, the extension and its fallback buffers gone. Returns the views decoded.
    The decoder's errors (a view it refuses) raise."""
    doc, blob = read_glb(src)
    views = doc.get("bufferViews", [])
    jobs, where = [], []
    for i, v in enumerate(views):
        x = meshopt_ext(v)
        if x is None:
            continue
        if x.get("buffer", 0) != 0:
            raise ValueError(f"{src}: view {i}'s compressed data is not in the BIN chunk")
        o = x.get("byteOffset", 0)
        jobs.append({"op": "decode", "data": blob[o:o + x["byteLength"]], "count": x["count"],
                     "stride": x["byteStride"], "mode": x["mode"], "filter": x.get("filter", "NONE")})
        where.append(i)
    decoded = dict(zip(where, oracle(jobs))) if jobs else {}
    parts, size = [], 0
    for i, v in enumerate(views):
        if i in decoded:
            if "error" in decoded[i]:
                raise ValueError(f"{src}: meshoptimizer refuses view {i}: {decoded[i]['error']}")
            data = decoded[i]["data"]
            if len(data) != v["byteLength"]:
                raise ValueError(f"{src}: view {i} decodes to {len(data)} bytes, not its byteLength {v['byteLength']}")
            v["extensions"] = {k: e for k, e in v["extensions"].items() if k not in MESHOPT}
            if not v["extensions"]:
                del v["extensions"]
        else:
            if v.get("buffer", 0) != 0:
                raise ValueError(f"{src}: view {i} is in a buffer other than the BIN chunk")
            o = v.get("byteOffset", 0)
            data = blob[o:o + v["byteLength"]]
        pad = _align(size) - size
        parts.append(b"\0" * pad + data)
        v["buffer"], v["byteOffset"] = 0, size + pad
        size += pad + len(data)
    doc["buffers"] = [{"byteLength": size}]
    for key in ("extensionsUsed", "extensionsRequired"):
        if key in doc:
            doc[key] = [e for e in doc[key] if e not in MESHOPT]
            if not doc[key]:
                del doc[key]
    write_glb(out, doc, b"".join(parts))
    return len(decoded)
