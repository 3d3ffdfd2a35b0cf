"""The Draco files of shared/corpus/gltf-compressed (glTF-Transform ``draco`` of three corpus
files): resampled with default options, their Draco primitives stay byte for byte and the
Khronos validator finds nothing new; measured with DracoPy, they give the figures of
their uncompressed sources; without it, upper bounds and one note."""
from __future__ import annotations

import sys
from collections import Counter

import numpy as np
import pytest
from draco_files import EXT, draco_views, required
from helpers import CORPUS, require, require_module, run_validator

import tweenkit as tk
from tweenkit import extras
from tweenkit.maths import quat as Q
from tweenkit.measurement.metrics import default_shell_distances, estimated_meshes, geometry_notes

DRACO = sorted((CORPUS / "gltf-compressed").glob("*.draco.glb"))
#: Each Draco file's uncompressed source in shared/corpus/gltf.
SOURCE = {"robot": "Robot/robot.glb", "RiggedFigure": "RiggedFigure/RiggedFigure.glb",
          "AnimatedMorphCube": "AnimatedMorphCube/AnimatedMorphCube.glb"}
#: glTF-Transform quantizes positions to 14 bits: sizes agree to 3e-4 of themselves.
RELATIVE = 1e-3


def _stem(p) -> str:
    return p.name.split(".")[0]


def _source(p):
    return CORPUS / "gltf" / SOURCE[_stem(p)]


@pytest.fixture(autouse=True)
def dracopy():
    require(extras.available("draco"), "DracoPy is missing (pip install -e '.[test]' installs it)")


def test_the_draco_files_are_there():
    assert [p.name for p in DRACO] == ["AnimatedMorphCube.draco.glb", "RiggedFigure.draco.glb", "robot.draco.glb"]
    for p in DRACO:
        assert required(p) == ([EXT], [EXT]) and _source(p).is_file()


@pytest.fixture(scope="module")
def resampled(tmp_path_factory):
    out = tmp_path_factory.mktemp("draco")
    done = {}
    for src in DRACO:
        new, _ = tk.resample(tk.load(src), tk.ResampleOptions())
        for suffix in (".glb", ".gltf"):
            (out / suffix[1:]).mkdir(exist_ok=True)
            target = out / suffix[1:] / (_stem(src) + suffix)
            tk.save(new, target)
            done[(src, suffix)] = target
    return done


@pytest.mark.parametrize("suffix", [".glb", ".gltf"])
@pytest.mark.parametrize("src", DRACO, ids=_stem)
def test_resampled_draco_primitives_are_byte_identical(src, suffix, resampled):
    out = resampled[(src, suffix)]
    before = draco_views(src)
    assert before and draco_views(out) == before
    assert required(out) == ([EXT], [EXT])


def test_resampled_outputs_add_no_validator_message(resampled):
    reports = run_validator(DRACO + list(resampled.values()))
    for (src, _), out in resampled.items():
        a, b = reports[str(src)], reports[str(out)]
        codes = Counter((m["code"], m["severity"]) for m in b["messages"])
        assert codes == Counter((m["code"], m["severity"]) for m in a["messages"]), out
        assert (b["numInfos"], b["numHints"]) <= (a["numInfos"], a["numHints"]), out


@pytest.mark.parametrize("src", DRACO, ids=_stem)
def test_metrics_match_the_uncompressed_source(src):
    draco, plain = tk.load(src), tk.load(_source(src))
    a, b = default_shell_distances(draco), default_shell_distances(plain)
    assert set(a) == set(b)
    for node in a:
        assert a[node] == pytest.approx(b[node], rel=RELATIVE), draco.node_name(node)
    new_a, _ = tk.resample(draco, tk.ResampleOptions(fps=24))
    new_b, _ = tk.resample(plain, tk.ResampleOptions(fps=24))
    ra, rb = tk.measure(draco, new_a), tk.measure(plain, new_b)
    assert len(ra.channels) == len(rb.channels) and len(ra.skins) == len(rb.skins)
    for x, y in zip(ra.channels, rb.channels):
        assert (x.node_index, x.path) == (y.node_index, y.path)
        assert x.max_distance == pytest.approx(y.max_distance, rel=RELATIVE, abs=1e-9)
    for x, y in zip(ra.skins, rb.skins):
        assert x.max_vertex_error == pytest.approx(y.max_vertex_error, rel=RELATIVE, abs=1e-9)
    # the animation data is not compressed: the resampled rotations agree by angle
    for anim_a, anim_b in zip(new_a.animations, new_b.animations):
        for ca, cb in zip(anim_a.channels, anim_b.channels):
            if ca.path == "rotation":
                assert np.degrees(Q.angle(ca.track.values, cb.track.values)).max() < 1e-6
    assert estimated_meshes(draco) == 0


def test_without_dracopy_shell_distances_are_upper_bounds(monkeypatch):
    src = CORPUS / "gltf-compressed" / "RiggedFigure.draco.glb"
    decoded = default_shell_distances(tk.load(src))
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    scene = tk.load(src)
    bounded = default_shell_distances(scene)
    assert all(bounded[n] >= decoded[n] * (1 - 1e-9) for n in decoded)
    assert any(bounded[n] > decoded[n] * 1.5 for n in decoded)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=24))
    assert tk.measure(scene, new).skins == []  # no vertices, no skinned-vertex error
    assert geometry_notes(scene) == ["1 Draco mesh measured from its POSITION min/max, not its vertices "
                                     "(pip install 'tweenkit[draco]' decodes it)"]


def _hausdorff(a: np.ndarray, b: np.ndarray) -> float:
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=2)
    return float(max(d.min(axis=1).max(), d.min(axis=0).max()))


def test_convert_to_usd_matches_the_source_mesh(tmp_path):
    require_module("pxr")
    from pxr import Usd, UsdGeom, UsdSkel

    from tweenkit.pipelines.convert import convert

    src = CORPUS / "gltf-compressed" / "RiggedFigure.draco.glb"
    convert(src, tmp_path / "draco.usda")
    convert(_source(src), tmp_path / "plain.usda")
    stages = [Usd.Stage.Open(str(tmp_path / f)) for f in ("draco.usda", "plain.usda")]
    meshes = [[p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)] for stage in stages]
    assert len(meshes[0]) == len(meshes[1]) == 1
    (a,), (b,) = meshes
    pa, pb = (np.array(UsdGeom.Mesh(m).GetPointsAttr().Get()) for m in (a, b))
    assert _hausdorff(pa, pb) < 1e-3 * np.ptp(pb, axis=0).max()  # glTF-Transform welds: counts differ
    fa, fb = (len(UsdGeom.Mesh(m).GetFaceVertexIndicesAttr().Get()) for m in (a, b))
    assert fa == fb
    wa, wb = (UsdSkel.BindingAPI(m).GetJointWeightsPrimvar() for m in (a, b))
    assert len(wa.Get()) == len(pa) * wa.GetElementSize() and wa.GetElementSize() == wb.GetElementSize()


def test_decoded_weights_are_written_out_summing_to_1(tmp_path, dracopy, validate):
    """RiggedFigure's Draco weights decode up to 2.4e-4 off a sum of 1 (quantized); written out
    decoded by convert they are renormalized, so the round trip back to glTF has no
    ACCESSOR_WEIGHTS_NON_NORMALIZED (it had 54)."""
    require_module("pxr")
    from pxr import Usd, UsdSkel

    from tweenkit.pipelines.convert import convert

    src = CORPUS / "gltf-compressed" / "RiggedFigure.draco.glb"
    usd, back = tmp_path / "fig.usda", tmp_path / "fig.glb"
    convert(src, usd)
    convert(usd, back)
    stage = Usd.Stage.Open(str(usd))
    for prim in stage.Traverse():
        w = UsdSkel.BindingAPI(prim).GetJointWeightsPrimvar()
        if w and w.HasAuthoredValue():
            rows = np.asarray(w.Get(), dtype=np.float64).reshape(-1, w.GetElementSize())
            assert np.abs(rows.sum(axis=1) - 1).max() < 1e-6
    codes = [m["code"] for m in validate([back])[str(back)]["messages"]]
    assert "ACCESSOR_WEIGHTS_NON_NORMALIZED" not in codes and validate([back])[str(back)]["numErrors"] == 0
