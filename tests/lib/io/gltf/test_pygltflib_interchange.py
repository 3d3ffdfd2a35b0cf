"""pygltflib's GLTF2 as the Python API's interchange type: ``tk.load(gltf2)`` / ``tk.from_gltf2``
and ``tk.as_gltf2``.

A GLTF2 pygltflib loaded from a file reads into the scene the file itself reads into
(animations' times and values; rotations compared by angle). A resampled scene handed
back as a GLTF2 is exactly the ``.glb`` tweenkit writes, and pygltflib saves it valid.
File URIs of a GLTF2 are read from ``base_dir`` under the rules of
:mod:`tweenkit.io.files.resources`, and refused without one.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest
from helpers import CORPUS, ROOT, corpus_gltf_files, run_validator
from pygltflib import GLTF2, BufferFormat, Image

import tweenkit as tk
from tweenkit.errors import InputError, UsageError
from tweenkit.io.gltf.model import document_json, gltf_from_dict
from tweenkit.maths import quat as Q

TANK = ROOT / "samples" / "tank.gltf"
FILES = corpus_gltf_files() + [TANK]
#: Both sides decode the same stored keys: only float64 rounding in the angle itself.
MAX_ANGLE_RAD = 1e-9


def _id(p):
    return p.name if p == TANK else str(p.relative_to(CORPUS / "gltf"))


def _pygltflib_load(path) -> GLTF2:
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # pygltflib warns where it loses data; none of these should
        return GLTF2().load(str(path))


@pytest.fixture(scope="module")
def loaded():
    """path -> the GLTF2 pygltflib loads from it (loading the corpus costs ~15 s: once)."""
    return {p: _pygltflib_load(p) for p in FILES}


def assert_same_scene(a, b):
    """Same nodes, skins and animations: times and non-rotation values exactly, rotations by angle."""
    assert [(n.name, n.parent, n.children, n.mesh, n.skin, n.morph_targets) for n in a.nodes] == \
           [(n.name, n.parent, n.children, n.mesh, n.skin, n.morph_targets) for n in b.nodes]
    for na, nb in zip(a.nodes, b.nodes):
        assert np.array_equal(na.translation, nb.translation) and np.array_equal(na.scale, nb.scale)
        assert float(Q.angle(na.rotation, nb.rotation)) <= MAX_ANGLE_RAD
        assert (na.matrix is None) == (nb.matrix is None)
        assert na.matrix is None or np.array_equal(na.matrix, nb.matrix)
    assert [(s.joints, s.inverse_bind.tolist()) for s in a.skins] == [(s.joints, s.inverse_bind.tolist()) for s in b.skins]
    assert [(x.name, len(x.channels), len(x.passthrough)) for x in a.animations] == \
           [(x.name, len(x.channels), len(x.passthrough)) for x in b.animations]
    for xa, xb in zip(a.animations, b.animations):
        for ca, cb in zip(xa.channels, xb.channels):
            assert (ca.node, ca.path, ca.pointer, ca.track.interpolation) == \
                   (cb.node, cb.path, cb.pointer, cb.track.interpolation)
            ta, tb = ca.track, cb.track
            assert np.array_equal(ta.times, tb.times)
            parts = [(ta.values, tb.values)]
            if ta.interpolation == "CUBICSPLINE":
                parts += [(ta.in_tangents, tb.in_tangents), (ta.out_tangents, tb.out_tangents)]
            for va, vb in parts:
                assert va.shape == vb.shape
                if ca.path == "rotation" and va is ta.values:
                    assert float(Q.angle(va, vb).max()) <= MAX_ANGLE_RAD
                else:
                    assert np.array_equal(va, vb)


@pytest.mark.parametrize("src", FILES, ids=_id)
def test_a_gltf2_reads_as_its_file_does(src, loaded):
    gltf = loaded[src]
    before = gltf.to_json()
    from_file = tk.load(src)
    from_gltf2 = tk.load(gltf, base_dir=src.parent)
    assert from_gltf2.format == "gltf"
    assert_same_scene(from_gltf2, from_file)
    assert gltf.to_json() == before  # read, not changed
    assert tk.from_gltf2(gltf, base_dir=src.parent).animations[0].channels[0].track.meta == \
           from_file.animations[0].channels[0].track.meta  # same accessors, same indices


def test_document_json_is_pygltflib_json(loaded):
    """The JSON a GLTF2 is read through is what pygltflib itself would save, computed faster."""
    for src, gltf in loaded.items():
        assert document_json(gltf) == json.loads(gltf.to_json()), src


def test_the_fast_builder_makes_what_pygltflib_makes(loaded):
    """as_gltf2's builder gives the objects GLTF2.from_json gives (Attributes, plain morph targets)."""
    for src in (CORPUS / "gltf/AnimatedMorphCube/AnimatedMorphCube.glb", TANK,
                CORPUS / "gltf/BlenderIO_24_animation_pointer/24_animation_pointer.gltf"):
        ref = loaded[src]
        built = gltf_from_dict(json.loads(ref.to_json()))
        assert built.to_json() == ref.to_json()
        assert [type(p.attributes) for m in built.meshes for p in m.primitives] == \
               [type(p.attributes) for m in ref.meshes for p in m.primitives]
        assert [type(t) for m in built.meshes for p in m.primitives for t in p.targets] == \
               [type(t) for m in ref.meshes for p in m.primitives for t in p.targets]


@pytest.fixture(scope="module")
def handed_back(loaded, tmp_path_factory):
    """Every file read as a GLTF2, resampled at 30 fps, handed back with as_gltf2 and saved by
    pygltflib as .glb; tweenkit's own .glb of the same scene beside it; one validator run."""
    out = tmp_path_factory.mktemp("gltf2")
    results = {}
    for i, src in enumerate(FILES):
        new, _ = tk.resample(tk.load(loaded[src], base_dir=src.parent), tk.ResampleOptions(fps=30))
        gltf = tk.as_gltf2(new)
        handed = (gltf.to_json(), gltf.binary_blob())  # before save(), which replaces gltf.asset
        saved = out / f"{i:02d}_{src.stem}.glb"
        assert gltf.save(str(saved))
        ours = out / f"{i:02d}_{src.stem}.tweenkit.glb"
        tk.save(new, ours)
        results[src] = (new, gltf, handed, saved, ours)
    return results, run_validator([r[3] for r in results.values()])


@pytest.mark.parametrize("src", FILES, ids=_id)
def test_resampled_gltf2_saved_by_pygltflib_is_valid(src, handed_back):
    results, reports = handed_back
    new, gltf, (handed_json, handed_blob), saved, ours = results[src]
    report = reports[str(saved)]
    assert report["numErrors"] == 0, [m for m in report["messages"] if m["severity"] == 0][:5]
    # as_gltf2 is exactly the .glb tweenkit writes, parsed as pygltflib parses it.
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        ref = GLTF2.load_from_bytes(ours.read_bytes())
    assert handed_json == ref.to_json()
    assert handed_blob == ref.binary_blob()
    # And the round trips read back what tweenkit's .glb holds (the resampled scene in float32):
    # in memory, and through the file pygltflib saved.
    written = tk.load(ours)
    assert_same_scene(tk.load(gltf), written)
    assert_same_scene(tk.load(saved), written)


@pytest.mark.filterwarnings("ignore:This file .* contains a binary blob:UserWarning")
def test_tank_gltf2_saved_as_gltf_and_bin(tmp_path, loaded):
    new, _ = tk.resample(tk.load(loaded[TANK], base_dir=TANK.parent), tk.ResampleOptions(fps=24))
    gltf = tk.as_gltf2(new)
    assert gltf.save(str(tmp_path / "t.gltf"))  # pygltflib writes the blob to t.bin
    assert run_validator([tmp_path / "t.gltf"])[str(tmp_path / "t.gltf")]["numErrors"] == 0
    tk.save(new, tmp_path / "ref.glb")
    assert_same_scene(tk.load(tmp_path / "t.gltf"), tk.load(tmp_path / "ref.glb"))


@pytest.mark.filterwarnings("ignore:Conversion will leave:UserWarning")
def test_data_uri_buffers_need_no_folder(loaded):
    src = CORPUS / "gltf/AnimatedTriangle/AnimatedTriangle.gltf"  # two data-URI buffers
    assert_same_scene(tk.load(loaded[src]), tk.load(src))
    embedded = _pygltflib_load(TANK)
    embedded.convert_buffers(BufferFormat.DATAURI)
    assert_same_scene(tk.load(embedded), tk.load(TANK))


@pytest.mark.filterwarnings("ignore:Conversion will leave:UserWarning")
def test_a_blob_built_in_memory(tmp_path):
    """A GLTF2 assembled in memory (buffer 0 without a URI, the data as its blob) reads too."""
    gltf = _pygltflib_load(TANK)
    gltf.convert_buffers(BufferFormat.DATAURI)
    gltf.convert_buffers(BufferFormat.BINARYBLOB)
    assert gltf.buffers[0].uri is None and gltf.binary_blob()
    gltf.set_binary_blob(bytearray(gltf.binary_blob()))  # mutable: tweenkit keeps its own copy
    scene = tk.load(gltf)
    gltf.binary_blob()[:] = bytes(len(gltf.binary_blob()))
    assert_same_scene(scene, tk.load(TANK))


# Refusals: a GLTF2's file URIs follow tweenkit.io.files.resources.

def _with_buffer_uri(uri: str) -> GLTF2:
    gltf = _pygltflib_load(TANK)
    gltf.buffers[0].uri = uri
    return gltf


def test_file_uris_without_base_dir_are_refused():
    with pytest.raises(InputError, match=r"^<GLTF2>: /buffers/0/uri: 'tank.bin' names a file, and a GLTF2 "
                                         r"given without a folder reads none; pass base_dir="):
        tk.load(_with_buffer_uri("tank.bin"))


@pytest.mark.parametrize("uri,message", [
    ("../secret.bin", "leads outside"),
    ("sub/../../secret.bin", "leads outside"),
    ("%2E%2E/secret.bin", "leads outside"),
    ("/etc/passwd", "is an absolute path"),
    ("file:///etc/passwd", "is an absolute path"),
    ("https://example.com/tank.bin", "never fetches a URI"),
    ("link.bin", "leads outside"),
])
def test_buffer_uris_outside_base_dir_are_refused(tmp_path, uri, message):
    inside, outside = tmp_path / "in", tmp_path / "out"
    inside.mkdir()
    outside.mkdir()
    (inside / "sub").mkdir()
    (outside / "secret.bin").write_bytes((TANK.parent / "tank.bin").read_bytes())
    (tmp_path / "secret.bin").write_bytes((TANK.parent / "tank.bin").read_bytes())
    os.symlink(outside / "secret.bin", inside / "link.bin")
    with pytest.raises(InputError, match=message) as err:
        tk.load(_with_buffer_uri(uri), base_dir=inside)
    assert err.value.file == str(inside / "<GLTF2>") and err.value.where == "/buffers/0/uri"


def test_uri_root_widens_the_trusted_tree(tmp_path):
    (tmp_path / "data").mkdir()
    (tmp_path / "docs").mkdir()
    (tmp_path / "data" / "tank.bin").write_bytes((TANK.parent / "tank.bin").read_bytes())
    gltf = _with_buffer_uri("../data/tank.bin")
    with pytest.raises(InputError, match="leads outside"):
        tk.load(gltf, base_dir=tmp_path / "docs")
    assert_same_scene(tk.load(gltf, base_dir=tmp_path / "docs", uri_root=tmp_path), tk.load(TANK))


@pytest.mark.filterwarnings("ignore:Conversion will leave:UserWarning")
def test_image_file_uris_are_refused_when_written_without_a_folder(tmp_path):
    gltf = _pygltflib_load(TANK)
    gltf.convert_buffers(BufferFormat.DATAURI)
    gltf.images = [Image(uri="tex.png")]
    scene = tk.load(gltf)  # reading animations needs no image
    with pytest.raises(InputError, match=r"/images/0/uri: 'tex.png' names a file"):
        tk.as_gltf2(scene)
    (tmp_path / "tex.png").write_bytes(b"\x89PNG\r\n\x1a\n")
    assert tk.as_gltf2(tk.load(gltf, base_dir=tmp_path)).images[0].bufferView is not None  # embedded


def test_wrong_arguments():
    with pytest.raises(UsageError, match="Expected a path or a pygltflib.GLTF2, got int."):
        tk.load(3)
    with pytest.raises(UsageError, match="Expected a pygltflib.GLTF2, got"):
        tk.from_gltf2(TANK)
    with pytest.raises(UsageError, match="base_dir is for a GLTF2"):
        tk.load(TANK, base_dir=TANK.parent)
    with pytest.raises(InputError, match="is not a folder"):
        tk.load(_pygltflib_load(TANK), base_dir=TANK)
    bad = _pygltflib_load(TANK)
    bad.asset.version = "1.0"
    with pytest.raises(InputError, match=r"^<GLTF2>: /asset/version: glTF version 1.0 is not supported"):
        tk.load(bad)


def test_reading_a_path_does_not_import_pygltflib(tmp_path):
    code = ("import sys, tweenkit as tk; s = tk.load(sys.argv[1]); n, _ = tk.resample(s, tk.ResampleOptions(fps=30)); "
            "tk.save(n, sys.argv[2]); print('pygltflib' in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code, str(TANK), str(tmp_path / "t.glb")],
                          capture_output=True, text=True, check=True, timeout=120)
    assert proc.stdout.strip() == "False"
