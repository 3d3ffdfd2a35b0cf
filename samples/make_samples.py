#!/usr/bin/env python3
"""Regenerate tweenkit's sample glTF 2.0 assets.

Run ``python samples/make_samples.py`` from anywhere: it writes the assets
next to itself, in ``samples/``:

``tank.gltf`` + ``tank.bin``
    The classic lecture tank.  Node hierarchy::

        0 tank (root, no mesh)
        1 └─ hull (box)
        2    ├─ wheel_FL   (cylinder, axle along X)
        3    ├─ wheel_FR
        4    ├─ wheel_RL
        5    ├─ wheel_RR
        6    └─ turret (box)
        7       └─ barrel (long thin cylinder along +Z, pivot at its breech)

    Animation "aim" (LINEAR rotations): the turret yaws 0° -> 90° -> 90°
    about +Y and then the barrel elevates 0° -> 0° -> -30° about X, both
    keyed at the three non-equidistant times 0, 0.5, 2.0 s (one shared input
    accessor).  The four wheels roll 0° -> 180° -> 540° about X over the same
    span; since a LINEAR rotation is slerped along the short arc between
    adjacent keys, the wheels have their own input keyed every 0.25 s
    (steps of at most 90°).

``gimbal_demo.gltf`` + ``.bin``
    Node "gimbal" (small box) with a LINEAR rotation whose Euler angles in
    order "xyz" (fixed axes, R = Rz·Ry·Rx) sweep the middle angle (Y, pitch)
    from -100° to +100° through ±90° (eased, so three keys lie beyond ±90°
    at each end; none is exactly ±90°) while X wobbles within ±20° and Z
    within ±15°.  17 keys at non-uniform times over 2 s.  Adjacent keys are
    kept in the same quaternion hemisphere.  The source Euler angles are
    stored in the animation sampler's ``extras``.

``flip_demo.gltf`` + ``.bin``
    Node "flipper" (small box) with a slow yaw 0° -> 140° about +Y in 8
    LINEAR keys at non-uniform times, where every other key is negated
    (q, -q, q, ... : the same rotations, alternate hemispheres).  A naive
    component-wise lerp spins the long way round; a correct slerp takes the
    short arc.

Only numpy and trimesh (for the box / cylinder geometry; tweenkit's
``samples`` extra: ``pip install -e ".[samples]"``) are needed; scipy is
used for the Euler -> quaternion conversion when it is installed and a small
numpy fallback otherwise (both give the same quaternions up to float
rounding).  The output is deterministic: running the script twice gives
byte-identical files.
"""

from __future__ import annotations

import json
import math
import os

import numpy as np

try:
    import trimesh
except ImportError:  # trimesh is tweenkit's "samples" extra, needed by this script alone
    raise SystemExit("make_samples.py needs trimesh for the box and cylinder meshes: "
                     "pip install -e '.[samples]' (or pip install trimesh)") from None

HERE = os.path.dirname(os.path.abspath(__file__))
GENERATOR = "tweenkit samples/make_samples.py"

# glTF enums
FLOAT = 5126
UNSIGNED_SHORT = 5123
UNSIGNED_INT = 5125
ARRAY_BUFFER = 34962
ELEMENT_ARRAY_BUFFER = 34963
TRIANGLES = 4

_COMPONENTS = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


# --------------------------------------------------------------------------
# quaternions (x, y, z, w)
# --------------------------------------------------------------------------

def quat_axis_angle(axis, degrees):
    """Unit quaternion (x, y, z, w) for a rotation of ``degrees`` about ``axis``."""
    axis = np.asarray(axis, dtype=np.float64)
    axis = axis / np.linalg.norm(axis)
    half = math.radians(degrees) / 2.0
    return np.array([*(axis * math.sin(half)), math.cos(half)], dtype=np.float64)


def _quat_mul(a, b):
    """Hamilton product a*b of (x, y, z, w) quaternions (rotation b, then a)."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ])


def quats_from_euler_xyz(angles_deg):
    """Quaternions (x, y, z, w) for extrinsic "xyz" Euler angles in degrees.

    Same convention as scipy's ``Rotation.from_euler("xyz", ...)``: rotate
    about fixed X, then fixed Y, then fixed Z, i.e. R = Rz @ Ry @ Rx.
    """
    angles_deg = np.asarray(angles_deg, dtype=np.float64)
    try:
        from scipy.spatial.transform import Rotation
    except ImportError:  # pragma: no cover - scipy is optional
        out = []
        for ax, ay, az in angles_deg:
            qx = quat_axis_angle([1, 0, 0], ax)
            qy = quat_axis_angle([0, 1, 0], ay)
            qz = quat_axis_angle([0, 0, 1], az)
            out.append(_quat_mul(qz, _quat_mul(qy, qx)))
        return np.array(out)
    return Rotation.from_euler("xyz", angles_deg, degrees=True).as_quat()


def same_hemisphere(quats):
    """Flip signs so each quaternion has a non-negative dot with the previous."""
    quats = np.array(quats, dtype=np.float64)
    for i in range(1, len(quats)):
        if np.dot(quats[i - 1], quats[i]) < 0.0:
            quats[i] = -quats[i]
    return quats


def unit_f32(quats):
    """Normalise in float64, then store as float32 (x, y, z, w)."""
    quats = np.asarray(quats, dtype=np.float64)
    quats = quats / np.linalg.norm(quats, axis=1, keepdims=True)
    return quats.astype(np.float32)


# --------------------------------------------------------------------------
# geometry
# --------------------------------------------------------------------------

def crease_shade(mesh, crease_deg=40.0):
    """Split a trimesh at sharp edges; return (positions, normals, indices).

    Each face corner gets the area-weighted mean normal of the faces around
    its vertex whose normals are within ``crease_deg`` of the corner's own
    face; corners with equal (vertex, normal) are merged again.  Boxes come
    out flat-shaded, cylinders smooth on the side with flat caps.
    """
    verts = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    fn = np.asarray(mesh.face_normals, dtype=np.float64)
    area = np.asarray(mesh.area_faces, dtype=np.float64)
    cos_crease = math.cos(math.radians(crease_deg))

    around = [[] for _ in range(len(verts))]
    for f, tri in enumerate(faces):
        for v in tri:
            around[v].append(f)

    index_of = {}
    positions, normals, indices = [], [], []
    for f, tri in enumerate(faces):
        for v in tri:
            n = np.zeros(3)
            for g in around[v]:
                if np.dot(fn[f], fn[g]) >= cos_crease:
                    n += fn[g] * area[g]
            n /= np.linalg.norm(n)
            key = (int(v), *np.round(n, 6).tolist())
            if key not in index_of:
                index_of[key] = len(positions)
                positions.append(verts[v])
                normals.append(n)
            indices.append(index_of[key])
    return (np.array(positions, dtype=np.float32),
            np.array(normals, dtype=np.float32),
            np.array(indices, dtype=np.uint32))


def box(extents, center=(0.0, 0.0, 0.0)):
    transform = np.eye(4)
    transform[:3, 3] = center
    return crease_shade(trimesh.creation.box(extents=extents, transform=transform))


def cylinder(radius, height, axis, sections=16, start_at_origin=False):
    """Cylinder along +X or +Z; centred, or spanning [0, height] if asked."""
    transform = np.eye(4)
    if axis == "x":  # trimesh cylinders run along Z: turn Z onto X
        transform[:3, :3] = [[0, 0, 1], [0, 1, 0], [-1, 0, 0]]
    elif axis != "z":
        raise ValueError(axis)
    if start_at_origin:
        transform[:3, 3] = transform[:3, 2] * (height / 2.0)
    mesh = trimesh.creation.cylinder(radius=radius, height=height,
                                     sections=sections, transform=transform)
    return crease_shade(mesh)


# --------------------------------------------------------------------------
# a small hand-written glTF writer
# --------------------------------------------------------------------------

def _floats(values):
    """float32 values as plain JSON floats (float32 -> float64 is exact)."""
    return [float(v) for v in np.asarray(values, dtype=np.float32).ravel()]


class GltfWriter:
    def __init__(self, name):
        self.name = name
        self.bin = bytearray()
        self.doc = {
            "asset": {"version": "2.0", "generator": GENERATOR},
            "scene": 0,
            "scenes": [{"name": "Scene", "nodes": []}],
            "nodes": [],
            "meshes": [],
            "materials": [],
            "animations": [],
            "accessors": [],
            "bufferViews": [],
            "buffers": [],
        }

    # -- raw data ----------------------------------------------------------
    def buffer_view(self, data: bytes, target=None):
        while len(self.bin) % 4:
            self.bin.append(0)
        view = {"buffer": 0, "byteOffset": len(self.bin), "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.bin += data
        self.doc["bufferViews"].append(view)
        return len(self.doc["bufferViews"]) - 1

    def accessor(self, array, type_, target=None, min_max=False):
        array = np.asarray(array)
        if array.dtype == np.float32:
            component = FLOAT
        elif array.dtype == np.uint16:
            component = UNSIGNED_SHORT
        elif array.dtype == np.uint32:
            component = UNSIGNED_INT
        else:
            raise TypeError(array.dtype)
        n = _COMPONENTS[type_]
        rows = array.reshape(-1, n)
        acc = {
            "bufferView": self.buffer_view(rows.tobytes(), target),
            "componentType": component,
            "count": int(rows.shape[0]),
            "type": type_,
        }
        if min_max:
            if component == FLOAT:
                acc["min"] = _floats(rows.min(axis=0))
                acc["max"] = _floats(rows.max(axis=0))
            else:
                acc["min"] = [int(v) for v in rows.min(axis=0)]
                acc["max"] = [int(v) for v in rows.max(axis=0)]
        self.doc["accessors"].append(acc)
        return len(self.doc["accessors"]) - 1

    # -- scene objects -----------------------------------------------------
    def material(self, name, rgb, metallic=0.0, roughness=0.8):
        self.doc["materials"].append({
            "name": name,
            "pbrMetallicRoughness": {
                "baseColorFactor": [float(c) for c in rgb] + [1.0],
                "metallicFactor": float(metallic),
                "roughnessFactor": float(roughness),
            },
        })
        return len(self.doc["materials"]) - 1

    def mesh(self, name, geometry, material):
        positions, normals, indices = geometry
        if int(indices.max()) < 65535:
            indices = indices.astype(np.uint16)
        prim = {
            "attributes": {
                "POSITION": self.accessor(positions, "VEC3", ARRAY_BUFFER, True),
                "NORMAL": self.accessor(normals, "VEC3", ARRAY_BUFFER),
            },
            "indices": self.accessor(indices, "SCALAR", ELEMENT_ARRAY_BUFFER),
            "material": material,
            "mode": TRIANGLES,
        }
        self.doc["meshes"].append({"name": name, "primitives": [prim]})
        return len(self.doc["meshes"]) - 1

    def node(self, name, parent=None, mesh=None, translation=None):
        node = {"name": name}
        if mesh is not None:
            node["mesh"] = mesh
        if translation is not None:
            node["translation"] = [float(v) for v in translation]
        self.doc["nodes"].append(node)
        index = len(self.doc["nodes"]) - 1
        if parent is None:
            self.doc["scenes"][0]["nodes"].append(index)
        else:
            self.doc["nodes"][parent].setdefault("children", []).append(index)
        return index

    def times(self, seconds):
        t = np.asarray(seconds, dtype=np.float32)
        assert np.all(np.diff(t) > 0), "key times must strictly increase"
        return self.accessor(t, "SCALAR", min_max=True)

    def rotations(self, quats):
        return self.accessor(unit_f32(quats), "VEC4")

    def animation(self, name, tracks, extras=None):
        """tracks: list of (node, input accessor, output accessor, sampler extras)."""
        anim = {"name": name, "channels": [], "samplers": []}
        for node, inp, out, s_extras in tracks:
            sampler = {"input": inp, "interpolation": "LINEAR", "output": out}
            if s_extras:
                sampler["extras"] = s_extras
            anim["samplers"].append(sampler)
            anim["channels"].append({
                "sampler": len(anim["samplers"]) - 1,
                "target": {"node": node, "path": "rotation"},
            })
        if extras:
            anim["extras"] = extras
        self.doc["animations"].append(anim)

    # -- output ------------------------------------------------------------
    def write(self, directory=HERE):
        while len(self.bin) % 4:
            self.bin.append(0)
        bin_name = self.name + ".bin"
        self.doc["buffers"] = [{"uri": bin_name, "byteLength": len(self.bin)}]
        text = json.dumps(self.doc, indent=2) + "\n"
        with open(os.path.join(directory, self.name + ".gltf"), "w",
                  encoding="utf-8", newline="\n") as fh:
            fh.write(text)
        with open(os.path.join(directory, bin_name), "wb") as fh:
            fh.write(bytes(self.bin))
        return os.path.join(directory, self.name + ".gltf")


# --------------------------------------------------------------------------
# the assets
# --------------------------------------------------------------------------

def make_tank(directory=HERE):
    g = GltfWriter("tank")
    m_hull = g.material("hull", (0.33, 0.42, 0.18))
    m_wheel = g.material("wheel", (0.08, 0.08, 0.08), roughness=0.9)
    m_turret = g.material("turret", (0.40, 0.50, 0.22))
    m_barrel = g.material("barrel", (0.30, 0.30, 0.32), metallic=0.8, roughness=0.4)

    wheel_r, wheel_w = 0.4, 0.3
    hull_mesh = g.mesh("hull", box([2.0, 0.6, 3.0]), m_hull)
    wheel_mesh = g.mesh("wheel", cylinder(wheel_r, wheel_w, "x", sections=16), m_wheel)
    turret_mesh = g.mesh("turret", box([1.2, 0.4, 1.2]), m_turret)
    barrel_mesh = g.mesh("barrel", cylinder(0.08, 1.6, "z", sections=12,
                                            start_at_origin=True), m_barrel)

    # +Z is forward, +Y up, so +X is the tank's left (glTF convention).
    tank = g.node("tank")
    hull = g.node("hull", tank, hull_mesh, [0.0, 0.7, 0.0])
    wheels = [
        g.node("wheel_FL", hull, wheel_mesh, [1.15, -0.3, 1.0]),
        g.node("wheel_FR", hull, wheel_mesh, [-1.15, -0.3, 1.0]),
        g.node("wheel_RL", hull, wheel_mesh, [1.15, -0.3, -1.0]),
        g.node("wheel_RR", hull, wheel_mesh, [-1.15, -0.3, -1.0]),
    ]
    turret = g.node("turret", hull, turret_mesh, [0.0, 0.5, 0.0])
    barrel = g.node("barrel", turret, barrel_mesh, [0.0, 0.05, 0.6])

    # Turret yaws first, then the barrel elevates: three non-equidistant keys.
    aim_times = [0.0, 0.5, 2.0]
    turret_deg = [0.0, 90.0, 90.0]       # about +Y
    barrel_deg = [0.0, 0.0, -30.0]       # about +X (negative = muzzle up)
    t_aim = g.times(aim_times)
    turret_out = g.rotations([quat_axis_angle([0, 1, 0], a) for a in turret_deg])
    barrel_out = g.rotations([quat_axis_angle([1, 0, 0], a) for a in barrel_deg])

    # Wheels roll forward 0 -> 180 -> 540 deg about +X (piecewise linear in
    # time through those keys), keyed every 0.25 s so that no step between
    # adjacent keys reaches 180 deg.
    wheel_times = np.arange(9) * 0.25
    wheel_deg = np.interp(wheel_times, aim_times, [0.0, 180.0, 540.0])
    t_wheel = g.times(wheel_times)
    wheel_out = g.rotations([quat_axis_angle([1, 0, 0], a) for a in wheel_deg])

    tracks = [
        (turret, t_aim, turret_out, {"axis": [0, 1, 0], "degrees": turret_deg}),
        (barrel, t_aim, barrel_out, {"axis": [1, 0, 0], "degrees": barrel_deg}),
    ]
    for w in wheels:
        tracks.append((w, t_wheel, wheel_out,
                       {"axis": [1, 0, 0], "degrees": wheel_deg.tolist()}))
    g.animation("aim", tracks)
    return g.write(directory)


def make_gimbal_demo(directory=HERE):
    g = GltfWriter("gimbal_demo")
    mat = g.material("gimbal", (0.8, 0.5, 0.1))
    mesh = g.mesh("gimbal", box([0.6, 0.2, 1.0]), mat)
    node = g.node("gimbal", mesh=mesh)

    n = 17
    u = np.arange(n) / (n - 1)
    times = 2.0 * (u - 0.03 * np.sin(2.0 * np.pi * u))  # non-uniform, 0 .. 2 s
    times = times.astype(np.float32).astype(np.float64)
    times[0], times[-1] = 0.0, 2.0
    s = times / 2.0
    x = 20.0 * np.sin(np.pi * times)               # first (about X), ±20°
    y = -100.0 * np.cos(np.pi * s)                  # middle (about Y), -100 .. +100
    z = 15.0 * np.cos(np.pi * times)                # last (about Z), ±15°
    euler = np.round(np.stack([x, y, z], axis=1), 4) + 0.0  # no -0.0

    quats = same_hemisphere(quats_from_euler_xyz(euler))
    t_acc = g.times(times)
    q_acc = g.rotations(quats)
    g.animation("gimbal_sweep", [(node, t_acc, q_acc, {
        "euler_order": "xyz (extrinsic, R = Rz*Ry*Rx)",
        "euler_degrees": euler.tolist(),
    })])
    return g.write(directory)


def make_flip_demo(directory=HERE):
    g = GltfWriter("flip_demo")
    mat = g.material("flipper", (0.15, 0.45, 0.8))
    mesh = g.mesh("flipper", box([1.0, 0.2, 0.4]), mat)
    node = g.node("flipper", mesh=mesh)

    times = np.array([0.0, 0.3, 0.5, 0.9, 1.2, 1.4, 1.75, 2.0])
    s = times / 2.0
    degrees = 140.0 * (3.0 * s**2 - 2.0 * s**3)     # smoothstep yaw 0 .. 140°
    degrees = np.round(degrees, 4) + 0.0
    quats = np.array([quat_axis_angle([0, 1, 0], a) for a in degrees])
    quats[1::2] *= -1.0                              # alternate hemispheres
    t_acc = g.times(times)
    q_acc = g.rotations(quats)
    g.animation("flip_yaw", [(node, t_acc, q_acc, {
        "axis": [0, 1, 0],
        "degrees": degrees.tolist(),
        "negated_keys": list(range(1, len(times), 2)),
    })])
    return g.write(directory)


def main(argv=None):
    import argparse

    ap = argparse.ArgumentParser(description="Regenerate tweenkit's sample glTF assets.")
    ap.add_argument("--out", default=HERE, help="folder to write into (default: next to this script)")
    out = ap.parse_args(argv).out
    for make in (make_tank, make_gimbal_demo, make_flip_demo):
        print("wrote", os.path.relpath(make(out), os.getcwd()))


if __name__ == "__main__":
    main()
