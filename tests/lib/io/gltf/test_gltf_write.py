"""glTF writing: what survives, what is dropped, containers, resources, atomicity."""
from __future__ import annotations

import json
import os

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from helpers import CORPUS, corpus_gltf_files, run_validator

import tweenkit as tk
from tweenkit.errors import OutputError, UsageError
from tweenkit.io.gltf import accessors as A

KEPT = ("asset", "scene", "scenes", "nodes", "materials", "textures", "samplers", "cameras",
        "extensionsUsed", "extensionsRequired", "extensions", "extras")


def _resolved(scene):
    """The document's non-animation content with accessor/image references replaced by data."""
    doc = scene.document
    raw = json.loads(json.dumps(doc.raw))

    def data(i):
        return A.decode(doc.raw, i, doc.buffer).tolist()

    for mesh in raw.get("meshes", []):
        for prim in mesh.get("primitives", []):
            prim["attributes"] = {k: data(v) for k, v in prim.get("attributes", {}).items()}
            if "indices" in prim:
                prim["indices"] = data(prim["indices"])
            prim["targets"] = [{k: data(v) for k, v in t.items()} for t in prim.get("targets", [])]
    for skin in raw.get("skins", []):
        if "inverseBindMatrices" in skin:
            skin["inverseBindMatrices"] = data(skin["inverseBindMatrices"])
    images = []
    for i, img in enumerate(raw.get("images", [])):
        if "bufferView" in img:
            v = raw["bufferViews"][img["bufferView"]]
            blob = doc.buffer(v["buffer"])
            images.append(blob[v.get("byteOffset", 0):v.get("byteOffset", 0) + v["byteLength"]])
        elif img["uri"].startswith("data:"):
            images.append(doc.resource(img["uri"], where=""))
        else:
            images.append(doc.resource_path(img["uri"]).read_bytes())
    return {k: raw.get(k) for k in KEPT}, raw.get("meshes"), raw.get("skins"), images


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("src", corpus_gltf_files(), ids=lambda p: str(p.relative_to(CORPUS / "gltf")))
def test_everything_but_animation_survives(tmp_path, src, suffix):
    scene = tk.load(src)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
    out = tmp_path / "out" / (src.stem + suffix)
    out.parent.mkdir()
    tk.save(new, out)
    back = tk.load(out)
    a, b = _resolved(scene), _resolved(back)
    assert a[0] == b[0]          # nodes, materials, textures, extensions... as they were
    assert a[1] == b[1]          # mesh data, decoded
    assert a[2] == b[2]          # skins and inverse bind matrices
    assert a[3] == b[3]          # image bytes
    # Old animation data is gone: every accessor is used by a mesh, a skin, or an animation.
    used = set()
    for m in back.document.raw.get("meshes", []):
        for p in m["primitives"]:
            used |= set(p["attributes"].values()) | ({p["indices"]} if "indices" in p else set())
            for t in p.get("targets", []):
                used |= set(t.values())
    used |= {s["inverseBindMatrices"] for s in back.document.raw.get("skins", []) if "inverseBindMatrices" in s}
    used |= {s[k] for an in back.document.raw.get("animations", []) for s in an["samplers"] for k in ("input", "output")}
    src_unused = len(scene.document.raw.get("accessors", [])) - len(
        {i for i in range(len(scene.document.raw.get("accessors", [])))} & (_all_refs(scene.document.raw)))
    assert len(back.document.raw.get("accessors", [])) - len(used) == src_unused


def _all_refs(raw):
    refs = set()
    for m in raw.get("meshes", []):
        for p in m["primitives"]:
            refs |= set(p["attributes"].values()) | ({p["indices"]} if "indices" in p else set())
            for t in p.get("targets", []):
                refs |= set(t.values())
    refs |= {s["inverseBindMatrices"] for s in raw.get("skins", []) if "inverseBindMatrices" in s}
    refs |= {s[k] for an in raw.get("animations", []) for s in an["samplers"] for k in ("input", "output")}
    return refs


def test_gltf_output_elsewhere_copies_images_and_validates(tmp_path):
    src = CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_01.gltf"
    out = tmp_path / "elsewhere" / "node01.gltf"
    out.parent.mkdir()
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    tk.save(new, out)
    assert (out.parent / "node01.bin").is_file()
    assert (out.parent / "Textures" / "BaseColor_Cube.png").read_bytes() == \
        (src.parent / "Textures" / "BaseColor_Cube.png").read_bytes()
    glb = tmp_path / "node01.glb"
    tk.save(new, glb)
    raw = tk.load(glb).document.raw
    assert all("uri" not in img for img in raw["images"]) and raw["images"][0]["mimeType"] == "image/png"
    rep = run_validator([out, glb])
    for path in (out, glb):
        assert rep[str(path)]["numErrors"] == 0 and rep[str(path)]["numWarnings"] == 0, rep[str(path)]


def _pointer_file(tmp_path):
    b = Builder()
    b.node(name="a")
    b.doc["materials"] = [{"pbrMetallicRoughness": {"baseColorFactor": [1, 1, 1, 1]}}]
    b.doc["extensionsUsed"] = ["KHR_animation_pointer"]
    t = b.accessor([0.0, 0.5, 2.0], minmax=True)
    q = b.accessor(quats_about_y([0, 80, 150]))
    c = b.accessor(np.tile([1.0, 0.5, 0.25, 1.0], (3, 1)))
    b.animation([("/nodes/0/rotation", None, t, q, "LINEAR"),
                 ("/materials/0/pbrMetallicRoughness/baseColorFactor", None, t, c, "LINEAR")])
    return b.write(tmp_path / "ptr.glb")


def test_pointer_rotations_written_back_as_pointers(tmp_path):
    src = _pointer_file(tmp_path)
    new, summary = tk.resample(tk.load(src), tk.ResampleOptions(fps=10))
    assert any("carried through unchanged" in n for n in summary.notes)
    out = tmp_path / "ptr_10.glb"
    tk.save(new, out)
    raw = tk.load(out).document.raw
    ch = raw["animations"][0]["channels"]
    assert ch[0]["target"] == {"path": "pointer",
                               "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/0/rotation"}}}
    assert ch[1]["target"]["extensions"]["KHR_animation_pointer"]["pointer"].startswith("/materials/0/")
    samplers = raw["animations"][0]["samplers"]
    assert raw["accessors"][samplers[ch[0]["sampler"]]["input"]]["count"] == 21
    assert raw["accessors"][samplers[ch[1]["sampler"]]["input"]]["count"] == 3  # carried through as it was
    rep = run_validator([out])[str(out)]
    assert rep["numErrors"] == 0, rep


def test_time_accessor_is_shared_and_min_max_exact(tmp_path):
    src = tk.load(CORPUS / "gltf" / "BlenderIO_03_skinned_cylinder" / "03_skinned_cylinder.gltf")
    new, _ = tk.resample(src, tk.ResampleOptions(fps=25))
    out = tk.save(new, tmp_path / "c.glb").files[-1]
    back = tk.load(out)
    raw = back.document.raw
    anim = raw["animations"][0]
    assert len({s["input"] for s in anim["samplers"]}) == 1
    for s in anim["samplers"]:
        for k in ("input", "output"):
            acc = raw["accessors"][s[k]]
            vals = A.decode(back.document.raw, s[k], back.document.buffer).astype(np.float32)
            assert acc["min"] == vals.min(axis=0).tolist() and acc["max"] == vals.max(axis=0).tolist()


def test_refuses_to_overwrite_inputs(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0], minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 90])), "LINEAR")])
    src = b.write(tmp_path / "a.gltf")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    with pytest.raises(UsageError, match="refusing to overwrite an input"):
        tk.save(new, src)
    # An output b.gltf writes b.bin: refuse when b.bin is the input's buffer.
    doc = json.loads(src.read_text())
    doc["buffers"][0]["uri"] = "b.bin"
    src.write_text(json.dumps(doc))
    (tmp_path / "a.bin").rename(tmp_path / "b.bin")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    with pytest.raises(UsageError, match=r"b\.bin: refusing to overwrite an input"):
        tk.save(new, tmp_path / "b.gltf")
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == before
    tk.save(new, src, overwrite_inputs=True)
    assert tk.load(src).animations[0].channels[0].track.keys == 31


def test_in_place_reuses_the_names_of_the_files_it_replaces(tmp_path):
    """Monster.gltf reading Monster0.bin: --in-place writes Monster0.bin again, not Monster.bin
    beside an unreferenced Monster0.bin."""
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0], minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 90])), "LINEAR")])
    src = b.write(tmp_path / "Monster.gltf")
    doc = json.loads(src.read_text())
    doc["buffers"][0]["uri"] = "Monster0.bin"
    src.write_text(json.dumps(doc))
    (tmp_path / "Monster.bin").rename(tmp_path / "Monster0.bin")
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    tk.save(new, src, overwrite_inputs=True)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["Monster.gltf", "Monster0.bin"]
    assert json.loads(src.read_text())["buffers"][0]["uri"] == "Monster0.bin"
    assert tk.load(src).animations[0].channels[0].track.keys == 31
    assert run_validator([src])[str(src)]["numErrors"] == 0
    # A new output keeps its own name: <name>.bin.
    tk.save(new, tmp_path / "out.gltf")
    assert json.loads((tmp_path / "out.gltf").read_text())["buffers"][0]["uri"] == "out.bin"


def test_failed_write_leaves_nothing(tmp_path, monkeypatch):
    src = CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_01.gltf"
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    (tmp_path / "afile").write_text("x")  # a file where a folder would be made
    with pytest.raises(OutputError):
        tk.save(new, tmp_path / "afile" / "sub" / "dir.glb")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile"]
    real = os.replace
    calls = []

    def failing(a, b):
        calls.append(b)
        if len(calls) == 2:
            raise OSError(28, "No space left on device", str(b))
        return real(a, b)

    monkeypatch.setattr(os, "replace", failing)
    with pytest.raises(OutputError, match="No space left"):
        tk.save(new, tmp_path / "x.gltf")
    monkeypatch.undo()
    left = sorted(p.name for p in tmp_path.rglob("*"))
    assert not [n for n in left if n.endswith(".tmp")]
    assert "x.gltf" not in left and "x.bin" not in left


def test_unknown_extension_keeps_old_accessors(tmp_path):
    b = Builder()
    b.node(name="n")
    b.doc["extensionsUsed"] = ["VENDOR_mystery"]
    b.doc["extensions"] = {"VENDOR_mystery": {"accessor": 1}}
    t = b.accessor([0.0, 1.0], minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 90])), "LINEAR")])
    new, _ = tk.resample(tk.load(b.write(tmp_path / "u.glb")), tk.ResampleOptions(fps=4))
    res = tk.save(new, tmp_path / "u4.glb")
    raw = tk.load(tmp_path / "u4.glb").document.raw
    assert len(raw["accessors"]) == 4 and raw["extensions"] == {"VENDOR_mystery": {"accessor": 1}}
    assert any("VENDOR_mystery" in n for n in res.notes)


@pytest.mark.parametrize("width", [1, 3, 4])
@pytest.mark.parametrize("keys", [1, 2, 301, 1801])
def test_extremes_match_numpy_bit_for_bit(width, keys):
    # The blocked min/max must give the very bits of stacked.min/max(axis=1), the sign of
    # a zero included (it is written to the JSON), whatever mix of ±0 and NaN the keys hold.
    from tweenkit.io.gltf.write import _as_float32, _extremes

    rng = np.random.default_rng(keys * 10 + width)
    for trial in range(4):
        stacked = rng.standard_normal((97, keys, width)).astype(np.float32)
        if trial >= 1:  # zeros of both signs
            stacked[rng.random(stacked.shape) < 0.3] = 0.0
            stacked[rng.random(stacked.shape) < 0.3] = -0.0
            # rows of one sign (zeros keep theirs), so a zero is the minimum or the maximum
            stacked[::2] = np.where(stacked[::2] == 0, stacked[::2], np.abs(stacked[::2]))
            stacked[1::4] = np.where(stacked[1::4] == 0, stacked[1::4], -np.abs(stacked[1::4]))
        if trial == 3:
            stacked[5, keys // 2, 0] = np.nan
        arrays = _as_float32(list(stacked.astype(np.float64) if trial == 2 else stacked))
        assert b"".join(a.tobytes() for a in arrays) == stacked.tobytes()
        lo, hi = _extremes(arrays)
        assert lo.tobytes() == stacked.min(axis=1).tobytes()
        assert hi.tobytes() == stacked.max(axis=1).tobytes()


def test_json_pieces_match_json_dumps():
    # The writer formats new accessors and bufferViews itself; the text must be what
    # json.dumps would write for the same objects.
    from tweenkit.io.gltf.write import _Builder, _dumps, _encoder, _new_views

    b = _Builder(2)
    b.times(np.array([0.0, 0.5, 1.0]))
    b.add(np.array([[0.0, -0.0, 1e-7, 1.0], [3.5, -2.25, 1e20, 0.1]], np.float32))
    b.add(np.array([[-0.0, 0.0, 5.0], [1.0, 2.0, 3.0]]))
    b.add(np.array([[1.0, 2.0, 3.0, 4.0], [0.0, -1e-30, 2.0, 3.0]], np.float32))
    runs = b.encode()
    firsts, views_text, end = _new_views(runs, 16)
    first_views = [7 + f for f in firsts]
    d = {"asset": {"version": "2.0"}, "accessors": [{"count": 1}], "bufferViews": [{"buffer": 0}], "x": "é"}
    enc = _encoder()
    text = b"".join(_dumps(d, {"accessors": lambda: [enc(d["accessors"])[1:-1], b.accessor_json(first_views)],
                               "bufferViews": lambda: [enc(d["bufferViews"])[1:-1], views_text]})).decode()
    accessors = d["accessors"] + b.accessor_dicts(first_views)
    views = json.loads("[" + views_text + "]")
    assert [v["byteOffset"] for v in views] == [16, 28, 60, 92]  # times, two VEC4, one VEC3
    assert end == 116
    expected = dict(d, accessors=accessors, bufferViews=d["bufferViews"] + views)
    assert text == json.dumps(expected, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
    assert '"min":[-0.0,0.0,3.0]' in text and '1.0000000200408773e+20' in text


def test_malformed_buffer_view_named_by_pointer(tmp_path):
    # The long arrays are type-checked in bulk first; a bad item still gets its own pointer.
    from tweenkit.errors import InputError

    src = CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_01.gltf"
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    raw = new.document.raw
    for key, bad, where in (("bufferViews", lambda v: v.update(byteLength=0), "/bufferViews/1/byteLength"),
                            ("bufferViews", lambda v: v.pop("buffer"), "/bufferViews/1/buffer"),
                            ("accessors", lambda a: a.update(bufferView=True), "/accessors/1/bufferView"),
                            ("accessors", lambda a: a.update(sparse=[]), "/accessors/1/sparse")):
        saved = raw[key][1]
        raw[key][1] = dict(saved)
        bad(raw[key][1])
        try:
            with pytest.raises(InputError, match=where):
                tk.save(new, tmp_path / "out.glb")
        finally:
            raw[key][1] = saved
    tk.save(new, tmp_path / "out.glb")


def test_pieces_survive_short_writes(tmp_path, monkeypatch):
    # Many small arrays go out through os.writev; a short write carries on where it stopped.
    from tweenkit.io.files import atomic as files

    if not hasattr(os, "writev"):
        pytest.skip("no writev here")
    pieces = [b"head", np.arange(12, dtype="<f4").reshape(4, 3), b"", bytearray(b"xy"),
              *[np.full((3, 4), i, dtype="<f4") for i in range(2500)]]
    expected = b"".join(bytes(memoryview(p).cast("B")) for p in pieces)
    real = os.writev
    calls = []

    def short(fd, buffers):
        calls.append(len(buffers))
        data = b"".join(bytes(memoryview(b).cast("B")) for b in buffers)
        return real(fd, [data[:max(1, len(data) // 3 - 5)]])

    monkeypatch.setattr(os, "writev", short)
    out = tmp_path / "p.bin"
    files.write_atomically([(out, pieces)])
    assert out.read_bytes() == expected
    assert max(calls) <= files.IOV_BATCH and len(calls) > 3


def test_data_uri_images_move_into_the_glb_binary_chunk(tmp_path):
    """A data-URI image written into a .glb goes into its BIN chunk (the validator warns
    DATA_URI_GLB otherwise, and base64 is a third larger); a .gltf keeps its data URI."""
    import base64

    src_dir = CORPUS / "gltf" / "AssetGenerator_Animation_Node"
    png = (src_dir / "Textures" / "BaseColor_Cube.png").read_bytes()
    doc = json.loads((src_dir / "Animation_Node_01.gltf").read_text())
    doc["images"][0]["uri"] = "data:image/png;base64," + base64.b64encode(png).decode()
    for b in doc["buffers"]:
        b["uri"] = str(src_dir / b["uri"])
    src = tmp_path / "inline.gltf"
    src.write_text(json.dumps(doc))
    scene = tk.load(src, uri_root=CORPUS)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
    glb, gltf = tmp_path / "out.glb", tmp_path / "out.gltf"
    written = tk.save(new, glb)
    assert written.notes == ["repaired 1 data-URI image(s) going into a .glb (moved into its binary chunk)"]
    out = tk.load(glb).document
    img = out.raw["images"][0]
    assert "uri" not in img and img["mimeType"] == "image/png"
    view = out.raw["bufferViews"][img["bufferView"]]
    assert bytes(out.buffer(0)[view.get("byteOffset", 0):view.get("byteOffset", 0) + view["byteLength"]]) == png
    assert glb.stat().st_size < len(png) * 4 / 3
    assert tk.save(new, gltf).notes == []
    assert json.loads(gltf.read_text())["images"][0]["uri"].startswith("data:image/png;base64,")
    rep = run_validator([glb])[str(glb)]
    assert rep["numErrors"] == 0 and "DATA_URI_GLB" not in {m["code"] for m in rep["messages"]}, rep
