"""KHR_draco_mesh_compression on a small Draco cube made by hand (``tests/draco_files.py``):
decoding, pass-through in writes, the shell distance from decoded vertices, the
POSITION min/max fallback without DracoPy, convert, and hostile Draco data."""
from __future__ import annotations

import sys

import numpy as np
import pytest
from draco_files import CUBE, EXT, FACES, draco_box, draco_views, required, with_view_bytes
from helpers import require, require_module

import tweenkit as tk
from tweenkit import extras
from tweenkit.errors import InputError
from tweenkit.io.compression.draco import header_faces
from tweenkit.measurement.metrics import default_shell_distances, estimated_meshes, geometry_notes

PRIM = "/meshes/0/primitives/0"
POINTER = f"{PRIM}/extensions/{EXT}"
#: 16-bit quantization of a unit cube: 1.5e-5 units; the cube's radius from (0, 0, 0).
QUANTUM = 1e-4
RADIUS = float(np.sqrt(1.5))


@pytest.fixture(autouse=True)
def dracopy():
    require(extras.available("draco"), "DracoPy is missing (pip install -e '.[test]' installs it)")


def without_dracopy(monkeypatch):
    monkeypatch.setitem(sys.modules, "DracoPy", None)


def _prim(scene):
    return scene.document.raw["meshes"][0]["primitives"][0]


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_decodes_positions_normals_uvs_and_indices(tmp_path, suffix):
    scene = tk.load(draco_box(tmp_path / f"box{suffix}"))
    doc, prim = scene.document, _prim(scene)
    np.testing.assert_allclose(doc.vertex_attribute(prim, "POSITION", PRIM), CUBE, atol=QUANTUM)
    np.testing.assert_array_equal(doc.primitive_indices(prim, PRIM), FACES.reshape(-1))
    n = doc.vertex_attribute(prim, "NORMAL", PRIM)
    np.testing.assert_allclose(np.linalg.norm(n, axis=1), 1.0, atol=1e-3)
    uv = doc.vertex_attribute(prim, "TEXCOORD_0", PRIM)
    assert uv.shape == (8, 2) and uv.min() >= -QUANTUM and uv.max() <= 1 + QUANTUM
    np.testing.assert_allclose(doc.mesh_positions(0), CUBE, atol=QUANTUM)
    assert estimated_meshes(scene) == 0 and geometry_notes(scene) == []


@pytest.mark.parametrize("src_suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
def test_resample_keeps_draco_primitives_byte_for_byte(tmp_path, src_suffix, suffix):
    src = draco_box(tmp_path / f"box{src_suffix}")
    new, _ = tk.resample(tk.load(src), tk.ResampleOptions(fps=30))
    out = tmp_path / "out" / f"box_30{suffix}"
    out.parent.mkdir()
    tk.save(new, out)
    before, after = draco_views(src), draco_views(out)
    assert len(before) == 1 and after == before  # the extension object and its view's bytes
    assert required(out) == ([EXT], [EXT])
    assert tk.load(out).animations[0].channels[0].track.keys == 31


def test_shell_distance_from_decoded_vertices(tmp_path):
    scene = tk.load(draco_box(tmp_path / "box.glb"))
    assert default_shell_distances(scene)[0] == pytest.approx(RADIUS, abs=QUANTUM)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=7))
    report = tk.measure(scene, new)
    assert report.channels[0].shell_distance == pytest.approx(RADIUS, abs=QUANTUM)
    assert geometry_notes(scene) == []


def test_without_dracopy_the_box_of_min_max_is_measured_and_noted(tmp_path, monkeypatch):
    src = draco_box(tmp_path / "box.glb", edit=lambda d: d["accessors"][1].update(max=[0.5, 2.0, 0.5]))
    without_dracopy(monkeypatch)
    assert not extras.available("draco")
    scene = tk.load(src)
    # the corners of min (-0.5, 0, -0.5) and max (0.5, 2, 0.5): farther than any vertex
    assert default_shell_distances(scene)[0] == pytest.approx(np.sqrt(0.5 + 4.0))
    assert estimated_meshes(scene) == 1
    assert geometry_notes(scene) == ["1 Draco mesh measured from its POSITION min/max, not its vertices "
                                     "(pip install 'tweenkit[draco]' decodes it)"]
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
    tk.save(new, tmp_path / "out.glb")  # writing needs no decoder
    assert draco_views(tmp_path / "out.glb") == draco_views(src)


def test_without_min_max_the_fallback_has_no_size(tmp_path, monkeypatch):
    def edit(d):
        del d["accessors"][1]["min"]
    src = draco_box(tmp_path / "box.glb", edit=edit)
    without_dracopy(monkeypatch)
    scene = tk.load(src)
    assert default_shell_distances(scene)[0] == 1.0  # FALLBACK_SHELL: nothing known to move
    assert estimated_meshes(scene) == 1


def test_convert_to_usd_decodes_the_mesh(tmp_path):
    require_module("pxr")
    from pxr import Usd, UsdGeom

    from tweenkit.pipelines.convert import convert

    convert(draco_box(tmp_path / "box.glb"), tmp_path / "box.usda")
    stage = Usd.Stage.Open(str(tmp_path / "box.usda"))
    (mesh,) = [UsdGeom.Mesh(p) for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    np.testing.assert_allclose(np.array(mesh.GetPointsAttr().Get()), CUBE, atol=QUANTUM)
    assert list(mesh.GetFaceVertexIndicesAttr().Get()) == FACES.reshape(-1).tolist()
    assert len(mesh.GetNormalsAttr().Get()) == 8
    st = np.array(UsdGeom.PrimvarsAPI(mesh).GetPrimvar("st").Get())
    np.testing.assert_allclose(st[:, 1], 1.0 - (CUBE[:, 2] + 0.5), atol=QUANTUM)  # v flipped


def test_convert_without_dracopy_names_the_primitive_and_the_extra(tmp_path, monkeypatch):
    require_module("pxr")
    from tweenkit.pipelines.convert import convert

    src = draco_box(tmp_path / "box.glb")
    without_dracopy(monkeypatch)
    with pytest.raises(InputError) as got:
        convert(src, tmp_path / "box.usda")
    assert got.value.where == POINTER and got.value.file == str(src)
    assert "pip install 'tweenkit[draco]'" in str(got.value) and "\n" not in str(got.value)
    assert not (tmp_path / "box.usda").exists()


def _views(d):
    return d["meshes"][0]["primitives"][0]["extensions"][EXT]


#: JSON edits of the cube -> (pointer, words of the message). Every one is refused before
#: the decoded data is trusted.
HOSTILE = {
    "view missing": (lambda d: _views(d).update(bufferView=99), POINTER + "/bufferView", "does not exist"),
    "view past its buffer": (lambda d: d["bufferViews"][0].update(byteLength=d["bufferViews"][0]["byteLength"] + 4096),
                             POINTER + "/bufferView", "runs past the end of buffer 0"),
    "vertex count": (lambda d: d["accessors"][1].update(count=9), POINTER + "/attributes",
                     "disagree on the vertex count"),
    "width": (lambda d: d["accessors"][3].update(type="VEC3"), POINTER + "/attributes/TEXCOORD_0",
              "Draco decoded 8×2 values, accessor 3 says 8×3"),
    "attribute id": (lambda d: _views(d)["attributes"].update(POSITION=7), POINTER + "/attributes/POSITION",
                     "no attribute with id 7"),
    "index count": (lambda d: d["accessors"][0].update(count=33), POINTER, "Draco decoded 36 indices, accessor 0 says 33"),
    "triangle count": (lambda d: d["accessors"][0].update(count=3), POINTER,
                       "the Draco data says 12 triangles, more than the 8 the accessors allow"),
    "absurd count": (lambda d: [a.update(count=10 ** 12) for a in d["accessors"][1:4]], "/accessors/1/count",
                     "too large to decode"),
    "attribute without accessor": (lambda d: _views(d)["attributes"].update(COLOR_0=3), PRIM + "/attributes/COLOR_0",
                                   "expected an index into /accessors"),
}


@pytest.mark.parametrize("case", HOSTILE)
def test_hostile_draco_json_is_refused_with_its_pointer(tmp_path, case):
    edit, where, words = HOSTILE[case]
    scene = tk.load(draco_box(tmp_path / "box.glb", edit=edit))  # reading the animation needs no mesh
    with pytest.raises(InputError) as got:
        default_shell_distances(scene)
    assert got.value.where == where and words in got.value.message, str(got.value)
    assert "\n" not in str(got.value)


@pytest.mark.parametrize("preserve_order", [True, False])  # sequential, edgebreaker
@pytest.mark.parametrize("metadata", [False, True])
def test_the_triangle_count_is_read_before_decoding(preserve_order, metadata):
    import DracoPy

    data = DracoPy.encode(CUBE, FACES, preserve_order=preserve_order, create_metadata=metadata)
    assert header_faces(data) == 12
    assert header_faces(data[:11]) is None and header_faces(b"DRACO\x02\x02\x00\x00\x00\x00\x08") is None


def test_corrupt_draco_bytes_are_an_input_error(tmp_path):
    bad = with_view_bytes(draco_box(tmp_path / "box.glb"), tmp_path / "bad.glb")
    scene = tk.load(bad)
    with pytest.raises(InputError) as got:
        scene.document.mesh_positions(0)
    assert got.value.where == POINTER and "Draco cannot decode bufferView 0" in got.value.message
    assert "\n" not in str(got.value)


def test_writer_refuses_a_draco_view_that_does_not_exist(tmp_path):
    scene = tk.load(draco_box(tmp_path / "box.glb", edit=lambda d: _views(d).update(bufferView=5)))
    with pytest.raises(InputError) as got:
        tk.save(scene, tmp_path / "out.glb")
    assert got.value.where == POINTER + "/bufferView" and "does not exist" in got.value.message
    assert not (tmp_path / "out.glb").exists()


@pytest.mark.parametrize("said", [9, 6])
def test_a_vertex_count_other_than_the_accessors_is_measured_decoded_with_one_note(tmp_path, capsys, said, dracopy):
    """A Draco Monster decodes 784 rows where its accessors say 780: the validator cannot see
    it and three.js draws the decoded vertices. Measured with them, one note, never refused;
    indices past the decoded vertices are still refused."""
    from helpers import run_cli

    path = draco_box(tmp_path / "box.glb", edit=lambda d: [a.update(count=said) for a in d["accessors"][1:4]])
    scene = tk.load(path)
    assert len(scene.document.mesh_positions(0)) == 8
    assert scene.document.draco_recounted == [(f"{path}: {PRIM}", 8, said)]
    notes = geometry_notes(scene)
    assert len(notes) == 1 and f"{PRIM} decodes 8 vertices, its accessors say {said}" in notes[0]
    code, _, err = run_cli(capsys, "check", path, "--fps", "30")  # measured: the vertices are decoded
    assert code in (0, 1) and err.count("Draco primitive(s) decode a vertex count") == 1, err
    code, _, err = run_cli(capsys, "convert", path, tmp_path / "box.usda")
    assert code == 0 and err.count("Draco primitive(s) decode a vertex count") == 1, err
