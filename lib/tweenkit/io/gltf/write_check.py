"""The writer's type check of a glTF source (:func:`check_writable`), before
:mod:`tweenkit.io.gltf.write` walks it.

The reader only needed the animation data; the writer also walks meshes, skins, nodes, images,
bufferViews, accessors and buffers, so each of those is checked first and a malformed one is an
:class:`~tweenkit.errors.InputError` with its JSON pointer. Long arrays (nodes, bufferViews,
accessors, animations) are first checked in a few C-speed passes; only when one fails is it
walked item by item, which finds the first bad item and raises the same error as always.
"""
from __future__ import annotations

from tweenkit.io.gltf.document import GltfDocument


def _all_of(objs, kind=dict) -> bool:
    """True when ``objs`` is a list of exactly ``kind`` (a C-speed pass, no per-item Python)."""
    return type(objs) is list and set(map(type, objs)) <= {kind}


def _ints_ok(values: list, minimum: int) -> bool:
    """True when every value is an ``int`` (not a bool) ≥ ``minimum``."""
    return set(map(type, values)) <= {int} and (not values or min(values) >= minimum)


def check_writable(doc: GltfDocument) -> None:
    """Type-check every part of ``doc``'s JSON the writer walks, in document order of kinds:
    the first malformed item raises."""
    c = _Check(doc)
    c.meshes()
    c.extensions_used()
    c.skins()
    c.nodes()
    c.images()
    c.buffer_views()
    c.accessors()
    c.animations()
    for bw, buf in c.objects("buffers"):
        c.j.str(buf, "uri", bw)


class _Check:
    """The checks of one document (``j``: its JSON reader, which raises with the pointer)."""

    def __init__(self, doc: GltfDocument):
        self.j = doc.json
        self.raw = doc.raw

    def objects(self, name):
        """``(pointer, object)`` of each item of the top-level array ``name``, each an object."""
        j = self.j
        for i, o in enumerate(j.list(self.raw, name, "")):
            if not isinstance(o, dict):
                j.fail(f"/{name}/{i}", f"expected an object, got {type(o).__name__}")
            yield f"/{name}/{i}", o

    def index_map(self, obj, key, where):
        """``obj[key]``, when present, maps names to accessor indices."""
        j = self.j
        m = obj.get(key, {})
        if not isinstance(m, dict):
            j.fail(f"{where}/{key}", f"expected an object, got {type(m).__name__}")
        for k, v in m.items():
            if isinstance(v, bool) or not isinstance(v, int):
                j.fail(f"{where}/{key}/{k}", f"expected an accessor index, got {v!r}"[:200])

    def ext(self, obj, where) -> dict:
        """``obj``'s extensions, an object of objects."""
        j = self.j
        e = obj.get("extensions", {})
        if not isinstance(e, dict):
            j.fail(f"{where}/extensions", f"expected an object, got {type(e).__name__}")
        for name, body in e.items():
            if not isinstance(body, dict):
                j.fail(f"{where}/extensions/{name}", f"expected an object, got {type(body).__name__}")
        return e

    def meshes(self):
        j = self.j
        for mw, mesh in self.objects("meshes"):
            for pi, prim in enumerate(j.list(mesh, "primitives", mw)):
                pw = f"{mw}/primitives/{pi}"
                if not isinstance(prim, dict):
                    j.fail(pw, f"expected an object, got {type(prim).__name__}")
                self.index_map(prim, "attributes", pw)
                j.int(prim, "indices", pw)
                for ti, tgt in enumerate(j.list(prim, "targets", pw)):
                    if not isinstance(tgt, dict):
                        j.fail(f"{pw}/targets/{ti}", f"expected an object, got {type(tgt).__name__}")
                    self.index_map({"t": tgt}, "t", f"{pw}/targets/{ti}")
                draco = self.ext(prim, pw).get("KHR_draco_mesh_compression")
                if draco is not None:  # copied byte for byte: its bufferView must exist (and fit, later)
                    dw = f"{pw}/extensions/KHR_draco_mesh_compression"
                    j.item("bufferViews", j.int(draco, "bufferView", dw), dw + "/bufferView")

    def extensions_used(self):
        for i, name in enumerate(self.j.list(self.raw, "extensionsUsed", "")):
            if not isinstance(name, str):
                self.j.fail(f"/extensionsUsed/{i}", f"expected an extension name, got {name!r}"[:200])

    def skins(self):
        for sw, skin in self.objects("skins"):
            self.j.int(skin, "inverseBindMatrices", sw)

    def node(self, nw, node):
        inst = self.ext(node, nw).get("EXT_mesh_gpu_instancing")
        if inst is not None:
            self.index_map(inst, "attributes", f"{nw}/extensions/EXT_mesh_gpu_instancing")

    def nodes(self):
        nodes = self.raw.get("nodes", [])
        if _all_of(nodes):  # only a node with extensions can fail now
            for i in [i for i, node in enumerate(nodes) if "extensions" in node]:
                self.node(f"/nodes/{i}", nodes[i])
        else:
            for nw, node in self.objects("nodes"):
                self.node(nw, node)

    def images(self):
        for iw, img in self.objects("images"):
            self.j.str(img, "uri", iw)
            self.j.int(img, "bufferView", iw)

    def buffer_views(self):
        j = self.j
        views = self.raw.get("bufferViews", [])
        if _all_of(views) and _ints_ok([v.get("buffer") for v in views], 0) \
                and _ints_ok([v.get("byteOffset", 0) for v in views], 0) \
                and _ints_ok([v.get("byteLength") for v in views], 1):
            return
        for vw, view in self.objects("bufferViews"):
            j.int(view, "buffer", vw, None)
            if "buffer" not in view:
                j.fail(vw + "/buffer", "bufferView has no buffer")
            j.int(view, "byteOffset", vw)
            j.int(view, "byteLength", vw, minimum=1)
            if "byteLength" not in view:
                j.fail(vw + "/byteLength", "bufferView has no byteLength")

    def sparse(self, aw, acc):
        j = self.j
        sparse = acc.get("sparse")
        if sparse is not None:
            if not isinstance(sparse, dict):
                j.fail(aw + "/sparse", f"expected an object, got {type(sparse).__name__}")
            for part in ("indices", "values"):
                if not isinstance(sparse.get(part), dict):
                    j.fail(f"{aw}/sparse/{part}", "expected an object")
                j.int(sparse[part], "bufferView", f"{aw}/sparse/{part}")

    def accessors(self):
        accessors = self.raw.get("accessors", [])
        if _all_of(accessors) and _ints_ok([a.get("bufferView", 0) for a in accessors], 0):
            for i in [i for i, acc in enumerate(accessors) if acc.get("sparse") is not None]:
                self.sparse(f"/accessors/{i}", accessors[i])
        else:
            for aw, acc in self.objects("accessors"):
                self.j.int(acc, "bufferView", aw)
                self.sparse(aw, acc)

    def animations(self):
        j = self.j
        anims = self.raw.get("animations", [])
        if _all_of(anims) and all(_all_of(a.get("samplers", [])) and _all_of(a.get("channels", []))
                                  for a in anims):
            return
        for aw, anim in self.objects("animations"):
            for si, smp in enumerate(j.list(anim, "samplers", aw)):
                if not isinstance(smp, dict):
                    j.fail(f"{aw}/samplers/{si}", f"expected an object, got {type(smp).__name__}")
            for ci, ch in enumerate(j.list(anim, "channels", aw)):
                if not isinstance(ch, dict):
                    j.fail(f"{aw}/channels/{ci}", f"expected an object, got {type(ch).__name__}")
