"""A UsdGeom.Mesh prim -> one glTF primitive (triangles), for :mod:`tweenkit.io.convert.gltf_from_usd`.

Default-time values. Faces are fan-triangulated; positions and normals are float32 in the
mesh's own space (a skinned mesh's geomBindTransform baked in, normals through its inverse
transpose, unit length); ``st`` becomes ``TEXCOORD_0`` with v flipped (glTF's origin is the
top left). When every primvar is per point the points are the vertices (indexed); otherwise
every face corner is a vertex of its own.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.errors import UsageError
from tweenkit.io.convert.gltf_buffer import GltfBuffer, f32
from tweenkit.io.convert.usd_from_gltf import unit_weights
from tweenkit.io.usd import blendshapes as B


@dataclass
class _Mesh:
    """A mesh's topology and primitive variables as read: ``pts`` (P, 3) float64, ``counts``
    and ``fvi`` int64, normals and st with their interpolation (None: absent); ``where`` is the
    prim path. ``vertex_only``: every primvar is per point, so points are the vertices."""
    where: str
    pts: np.ndarray
    counts: np.ndarray
    fvi: np.ndarray
    normals: object
    n_interp: str
    st: object
    st_interp: str | None
    vertex_only: bool = False


def mesh_primitive(pxr, prim, b: GltfBuffer, file, skin=None) -> dict:
    """A glTF primitive from a UsdGeom.Mesh prim (default-time values). ``skin``: None or
    (joint indices (V, K), weights (V, K), geomBindTransform 4×4 to bake into the points)."""
    m = _read_mesh(pxr, prim, file)
    geom = None if skin is None else np.asarray(skin[2], dtype=np.float64)
    if geom is not None and not np.array_equal(geom, np.eye(4)):
        m.pts = m.pts @ geom[:3, :3].T + geom[:3, 3]
    else:
        geom = None
    corners = _fan_corners(m.counts)
    if m.vertex_only:
        P = m.pts
        N = None if m.normals is None else np.array(m.normals, dtype=np.float64).reshape(-1, 3)
        T = None if m.st is None else np.array(m.st, dtype=np.float64).reshape(-1, 2)
        indices = m.fvi[corners]
    else:
        P = m.pts[m.fvi]
        N = _per_corner(m, m.normals, m.n_interp, "normals", file)
        T = _per_corner(m, m.st, m.st_interp, "primvars:st", file)
        indices = corners
    attrs = {"POSITION": b.add(f32(P), "VEC3", 5126, 34962, minmax=True)}
    if N is not None and geom is not None:
        N = N @ np.linalg.inv(geom[:3, :3])  # normals: inverse transpose
    if N is not None:
        lengths = np.linalg.norm(N, axis=1, keepdims=True)
        N = np.where(lengths > 0, N / np.where(lengths > 0, lengths, 1), [[0.0, 1.0, 0.0]])
        attrs["NORMAL"] = b.add(f32(N), "VEC3", 5126, 34962)
    if T is not None:
        attrs["TEXCOORD_0"] = b.add(f32(np.stack([T[:, 0], 1.0 - T[:, 1]], axis=1)), "VEC2", 5126, 34962)
    if skin is not None:
        _skin_attributes(m, b, attrs, skin, file)
    if len(P) < 65536:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint16), "SCALAR", 5123, 34963)
    else:
        ind = b.add(np.ascontiguousarray(indices, dtype=np.uint32), "SCALAR", 5125, 34963)
    out = {"attributes": attrs, "indices": ind, "mode": 4}
    targets = _morph_targets(pxr, prim, m, b, geom, N is not None, file)
    if targets:
        out["targets"] = targets
    return out


def _read_mesh(pxr, prim, file) -> _Mesh:
    """Points, faces, normals and st of a Mesh; UsageError (prim path) for faces that do not
    index the points, and for leftHanded orientation."""
    UsdGeom = pxr.UsdGeom
    mesh = UsdGeom.Mesh(prim)
    where = str(prim.GetPath())
    pts = mesh.GetPointsAttr().Get()
    counts = mesh.GetFaceVertexCountsAttr().Get()
    fvi = mesh.GetFaceVertexIndicesAttr().Get()
    if pts is None or counts is None or fvi is None:
        raise UsageError(f"{file}: {where}: mesh without points, faceVertexCounts or faceVertexIndices")
    pts = np.array(pts, dtype=np.float64).reshape(-1, 3)
    counts = np.array(counts, dtype=np.int64)
    fvi = np.array(fvi, dtype=np.int64)
    if counts.sum() != len(fvi) or (len(fvi) and (fvi.min() < 0 or fvi.max() >= len(pts))) or np.any(counts < 3):
        raise UsageError(f"{file}: {where}: faceVertexCounts / faceVertexIndices do not describe faces of the "
                         f"{len(pts)} points")
    n_interp = mesh.GetNormalsInterpolation()
    normals = mesh.GetNormalsAttr().Get() if mesh.GetNormalsAttr().HasAuthoredValue() else None
    if normals is None:
        pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("normals")
        if pv and pv.HasAuthoredValue():
            normals, n_interp = pv.ComputeFlattened(), pv.GetInterpolation()
    st, st_interp = None, None
    pv = UsdGeom.PrimvarsAPI(prim).GetPrimvar("st")
    if pv and pv.HasAuthoredValue():
        st, st_interp = pv.ComputeFlattened(), pv.GetInterpolation()
    if mesh.GetOrientationAttr().Get() == UsdGeom.Tokens.leftHanded:
        raise UsageError(f"{file}: {where}: leftHanded orientation is not supported by convert")
    m = _Mesh(where, pts, counts, fvi, normals, n_interp, st, st_interp)
    m.vertex_only = all(x is None or (i in ("vertex", "varying") and len(x) == len(pts))
                        for x, i in ((normals, n_interp), (st, st_interp)))
    return m


def _fan_corners(counts: np.ndarray) -> np.ndarray:
    """Fan triangulation of each face, as face-corner offsets: face ``f`` starting at corner
    ``s`` with ``c`` corners gives ``(s, s+k, s+k+1)`` for ``k`` in 1 … c-2, faces in order."""
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    per_face = counts - 2
    face = np.repeat(np.arange(len(counts)), per_face)
    k = np.arange(len(face), dtype=np.int64) - np.repeat(np.cumsum(per_face) - per_face, per_face) + 1
    s = starts[face]
    return np.stack([s, s + k, s + k + 1], axis=1).reshape(-1)


def _per_corner(m: _Mesh, values, interp, name: str, file) -> np.ndarray | None:
    """A primvar's values per face corner, from its interpolation; UsageError when its length
    does not fit it."""
    if values is None:
        return None
    v = np.array(values, dtype=np.float64).reshape(len(values), -1)
    if interp in ("vertex", "varying") and len(v) == len(m.pts):
        return v[m.fvi]
    if interp == "faceVarying" and len(v) == len(m.fvi):
        return v
    if interp == "uniform" and len(v) == len(m.counts):
        return np.repeat(v, m.counts, axis=0)
    if interp == "constant" and len(v) >= 1:
        return np.repeat(v[:1], len(m.fvi), axis=0)
    raise UsageError(f"{file}: {m.where}: {name} has {len(v)} values for {interp} interpolation")


def _skin_attributes(m: _Mesh, b: GltfBuffer, attrs: dict, skin, file) -> None:
    """``JOINTS_n`` (uint16) and ``WEIGHTS_n`` (float32, rows summing to 1) in sets of four
    influences per vertex."""
    J, W = np.asarray(skin[0], dtype=np.int64), np.asarray(skin[1], dtype=np.float64)
    if len(J) != len(m.pts):
        raise UsageError(f"{file}: {m.where}: {len(J)} joint influences for {len(m.pts)} points")
    if not m.vertex_only:
        J, W = J[m.fvi], W[m.fvi]
    k = -(-J.shape[1] // 4) * 4
    J = np.pad(J, ((0, 0), (0, k - J.shape[1])))
    W = unit_weights(np.pad(W, ((0, 0), (0, k - W.shape[1]))))  # UsdSkel does not require sums of 1
    for n in range(k // 4):
        attrs[f"JOINTS_{n}"] = b.add(np.ascontiguousarray(J[:, 4 * n:4 * n + 4], dtype=np.uint16), "VEC4", 5123,
                                     34962)
        attrs[f"WEIGHTS_{n}"] = b.add(f32(W[:, 4 * n:4 * n + 4]), "VEC4", 5126, 34962)


def _morph_targets(pxr, prim, m: _Mesh, b: GltfBuffer, geom, has_normals: bool, file) -> list[dict]:
    """The mesh's blend shapes as morph targets: position offsets (and normal offsets when the
    primitive has normals), through the geomBindTransform like the points."""
    _, shapes = B.mesh_blend_shapes(pxr, prim, len(m.pts), file)
    targets = []
    for off, nrm in shapes:
        if geom is not None:
            off = off @ geom[:3, :3].T
            nrm = None if nrm is None else nrm @ np.linalg.inv(geom[:3, :3])
        target = {"POSITION": b.add(f32(off if m.vertex_only else off[m.fvi]), "VEC3", 5126, 34962, minmax=True)}
        if nrm is not None and has_normals:
            target["NORMAL"] = b.add(f32(nrm if m.vertex_only else nrm[m.fvi]), "VEC3", 5126, 34962)
        targets.append(target)
    return targets
