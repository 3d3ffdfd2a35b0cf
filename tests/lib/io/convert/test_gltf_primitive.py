"""tweenkit.io.convert.gltf_primitive: a UsdGeom.Mesh of mixed polygons becomes one glTF triangle
primitive, every face fanned from its first corner, in face order."""
from __future__ import annotations

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from pxr import Gf, Usd, UsdGeom, Vt  # noqa: E402

from tweenkit.errors import UsageError  # noqa: E402
from tweenkit.io.convert.gltf_buffer import GltfBuffer  # noqa: E402
from tweenkit.io.convert.gltf_primitive import mesh_primitive  # noqa: E402
from tweenkit.io.usd.stage import pxr_modules  # noqa: E402

# A triangle, a quad and a pentagon over 8 points (corners listed per face).
COUNTS = [3, 4, 5]
FACES = [[0, 1, 2], [1, 3, 4, 2], [3, 5, 6, 7, 4]]


def _mesh(tmp_path, normals_interp=None):
    stage = Usd.Stage.CreateNew(str(tmp_path / "m.usda"))
    mesh = UsdGeom.Mesh.Define(stage, "/M")
    pts = [Gf.Vec3f(float(i), float(i % 3), 0.0) for i in range(8)]
    mesh.CreatePointsAttr(Vt.Vec3fArray(pts))
    mesh.CreateFaceVertexCountsAttr(Vt.IntArray(COUNTS))
    mesh.CreateFaceVertexIndicesAttr(Vt.IntArray([i for f in FACES for i in f]))
    if normals_interp == "faceVarying":
        mesh.CreateNormalsAttr(Vt.Vec3fArray([Gf.Vec3f(0, 0, 2)] * 12))
        mesh.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)
    return stage, stage.GetPrimAtPath("/M")  # the stage too: a prim outlives no stage


def _accessor(b: GltfBuffer, i: int, dtype) -> np.ndarray:
    acc = b.accessors[i]
    view = b.views[acc["bufferView"]]
    return np.frombuffer(bytes(b.blob[view["byteOffset"]:view["byteOffset"] + view["byteLength"]]), dtype=dtype)


def _fan(faces):
    """Fan triangulation written out face by face, as the corners of each face."""
    return [(f[0], f[k], f[k + 1]) for f in faces for k in range(1, len(f) - 1)]


def test_vertex_mesh_is_indexed_points_fanned_per_face(tmp_path):
    b = GltfBuffer()
    _stage, prim = _mesh(tmp_path)
    out = mesh_primitive(pxr_modules(), prim, b, tmp_path / "m.usda")
    tris = _accessor(b, out["indices"], "<u2").reshape(-1, 3)
    assert [tuple(t) for t in tris.tolist()] == _fan(FACES)
    assert b.accessors[out["attributes"]["POSITION"]]["count"] == 8


def test_face_varying_normals_make_one_vertex_per_corner(tmp_path):
    b = GltfBuffer()
    _stage, prim = _mesh(tmp_path, "faceVarying")
    out = mesh_primitive(pxr_modules(), prim, b, tmp_path / "m.usda")
    corners = np.cumsum([0] + COUNTS[:-1])
    expected = _fan([[s + k for k in range(c)] for s, c in zip(corners, COUNTS)])
    tris = _accessor(b, out["indices"], "<u2").reshape(-1, 3)
    assert [tuple(t) for t in tris.tolist()] == expected
    n = _accessor(b, out["attributes"]["NORMAL"], "<f4").reshape(-1, 3)
    assert n.shape == (12, 3) and np.all(n == [0, 0, 1])  # unit length


def test_faces_that_do_not_index_the_points_are_refused_with_the_prim(tmp_path):
    _stage, prim = _mesh(tmp_path)
    UsdGeom.Mesh(prim).GetFaceVertexCountsAttr().Set(Vt.IntArray([3, 4, 2]))
    with pytest.raises(UsageError, match="/M: faceVertexCounts"):
        mesh_primitive(pxr_modules(), prim, GltfBuffer(), tmp_path / "m.usda")
