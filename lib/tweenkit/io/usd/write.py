""":class:`~tweenkit.model.scene.Scene` (read from USD) -> USD (``.usda``, ``.usdc``, ``.usd``, ``.usdz``).

The writer starts from the source's root layer (a copy: the input layer is
never edited) and authors the resampled channels there, with the Sdf API:

* **Time.** Frame times (seconds) become time codes in the stage's resolved
  timeCodesPerSecond, which is authored explicitly in the output so its
  meaning cannot change. Codes within float32 rounding of a value with four
  decimals are snapped to it (``0.8``, not ``0.80000001``).
* **Op stacks.** Each animated op keeps its name, op type and precision:

  - when the resampled rotation is USD's own curve (``--method auto`` or
    ``euler``; checked: within 1e-3° at every frame), every animated op
    gets its own value at the new frames, evaluated as USD does, so Euler
    ops keep their authored angles (a 0 → 360° spin stays a spin, a 1440°
    one four turns) and several animated ops stay separate;
  - otherwise (``slerp``/``lerp``) the op is solved from the new rotation
    (``R_op = A⁻¹ · R · B⁻¹`` with the other ops' rotations ``A`` before and
    ``B`` after it) and written as continuous angles in its own order
    (:func:`tweenkit.maths.euler.decompose`, aligned with the authored angles at
    the first frame), with a note giving the largest deviation from USD's
    curve. This needs exactly one animated rotation op;
  - ``write_orient=True`` replaces the run of rotation ops holding the
    animated ones by one ``xformOp:orient`` (same precision) in
    ``xformOpOrder``.

* **UsdSkel.** ``rotations`` / ``translations`` / ``scales`` get one array
  per new frame, in their own value types.
* **Everything else survives**: prims, meshes, materials, metadata, other
  attributes and their samples, composition arcs. Nothing is flattened
  unless ``flatten=True``; when the animation lives in a sublayer or a
  referenced layer, the new samples are authored in the root layer as
  overrides (that layer is unchanged) and a note says so. Relative asset
  paths are re-anchored when the output is in another folder.
* startTimeCode / endTimeCode are kept when authored (a note says when new
  frames lie outside them) and authored from the new frames when not.
* **Files.** The layer becomes bytes in memory (``.usda``: ``ExportToString``)
  or in a private temporary folder that is always removed (``.usdc``/``.usd``:
  pxr's export; ``.usdz``: the package), and those bytes are written by
  :func:`tweenkit.io.files.atomic.write_atomically` (a temporary file in the target
  folder, renamed into place). ``.usdz`` output repackages a ``.usdz`` input
  with its other files as they were, or packages a layer and its dependencies
  (``UsdUtils``).
* **Failures** (a full disk, a read-only folder, pxr refusing the export) are
  one :class:`~tweenkit.errors.OutputError` naming the target; USD's own
  messages are captured (:mod:`tweenkit.io.usd.diagnostics`), never printed,
  and nothing is left behind.
"""
from __future__ import annotations

import os
import re
import shutil
import tempfile
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tweenkit.errors import OutputError, UsageError
from tweenkit.io.files.atomic import WriteResult, guard_targets, write_atomically
from tweenkit.io.usd.curves import (
    AXIS_OPS,
    EULER3_OPS,
    compose,
    lerp_samples,
    matrix_trs,
    trs_matrix,
)
from tweenkit.io.usd.diagnostics import captured, tf_error_text
from tweenkit.io.usd.stage import UsdDocument, pxr_modules
from tweenkit.io.usd.package import unpack
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track
from tweenkit.model.scene import Scene

#: A resampled rotation within this many degrees of the source curve at every frame is
#: "the source curve" (float32 rounding of unit quaternions is ~1e-5°).
FAITHFUL_DEG = 1e-3


@dataclass(frozen=True)
class UsdWriteOptions:
    """write_orient: convert animated Euler ops to one ``xformOp:orient`` each.
    flatten: write the flattened stage (every layer merged) instead of the root layer."""

    write_orient: bool = False
    flatten: bool = False


USD_WRITE_DEFAULTS = UsdWriteOptions()


# ---------------------------------------------------------------------------------------------
# Values -> Gf / Vt (the USD boundary: quaternions become real-first here)


def _vec_class(pxr, type_name: str):
    base = type_name.rstrip("[]")
    return {"float3": pxr.Gf.Vec3f, "double3": pxr.Gf.Vec3d, "half3": pxr.Gf.Vec3h}.get(base)


#: Gf value class -> (Vt array class, the dtype its numpy rows are built from).
_VT_OF = {"Vec3f": ("Vec3fArray", np.float32), "Vec3d": ("Vec3dArray", np.float64),
          "Vec3h": ("Vec3hArray", np.float16), "quatf": ("QuatfArray", np.float32),
          "quatd": ("QuatdArray", np.float64), "quath": ("QuathArray", np.float16)}


def _gf_values(pxr, kind: str, rows: np.ndarray) -> list:
    """Rows ``(N, C)`` -> ``N`` Gf values of ``kind`` (a Gf vector class name or a quat type
    name; quaternion rows are x, y, z, w), built in one Vt array: the same rounding as one
    ``Gf.Vec3f(*row)`` per row (float64 -> float32 / half is round-to-nearest either way),
    ~6x faster at a million rows."""
    cls, dtype = _VT_OF[kind]
    return list(getattr(pxr.Vt, cls).FromNumpy(np.ascontiguousarray(rows, dtype=dtype)))


def _op_python_values(pxr, op_type: str, type_name: str, values: np.ndarray) -> list:
    """Op values (tweenkit units) -> Python/Gf values in the file's units, one per frame."""
    if op_type in AXIS_OPS:
        return np.degrees(values[:, 0]).astype(np.float64).tolist()
    if op_type in EULER3_OPS:
        xyz = E.pack_xyz(np.degrees(values), EULER3_OPS[op_type])  # USD packs X, Y, Z whatever the order
        cls = _vec_class(pxr, type_name)
        return _gf_values(pxr, cls.__name__, xyz)
    if op_type == "orient":
        return _gf_values(pxr, type_name, values)
    if op_type == "transform":  # column -> row vectors
        return list(pxr.Vt.Matrix4dArray.FromNumpy(np.ascontiguousarray(np.transpose(values, (0, 2, 1)),
                                                                          dtype=np.float64)))
    cls = _vec_class(pxr, type_name)
    if cls is None:
        return np.asarray(values, dtype=np.float64).reshape(-1).tolist()
    return _gf_values(pxr, cls.__name__, values)


def _array_values(pxr, type_name: str, data: np.ndarray) -> list:
    """(T, J, C) arrays -> one Vt array per frame of the attribute's own type."""
    Vt = pxr.Vt
    table = {"quatf[]": (Vt.QuatfArray, np.float32), "quatd[]": (Vt.QuatdArray, np.float64),
             "quath[]": (Vt.QuathArray, np.float16), "float3[]": (Vt.Vec3fArray, np.float32),
             "double3[]": (Vt.Vec3dArray, np.float64), "half3[]": (Vt.Vec3hArray, np.float16)}
    if type_name not in table:
        raise OutputError(f"cannot write SkelAnimation values of type {type_name}")
    cls, dtype = table[type_name]
    # Vt quaternion arrays take x, y, z, w rows: Gf stores the imaginary part first.
    return [cls.FromNumpy(np.ascontiguousarray(frame, dtype=dtype)) for frame in data]


# ---------------------------------------------------------------------------------------------
# Time


def time_codes(seconds: np.ndarray, tcps: float) -> np.ndarray:
    """Time codes (``seconds * tcps``) for key times in seconds, each snapped to four decimals
    when the snapped code still reads back (``code / tcps``) within half a float32 step of
    its time: a key time stored as float32 (glTF) comes back as the very same float32, and
    a code like 24.0000003 (float32 noise on frame 24) is written as 24.

    Why half a step, not one: a code off by a whole float32 step of its time moves the key,
    and a joint turning at 1,444°/s then comes back 0.003° off (BrainStem, 591.99934387
    snapped to 591.9993)."""
    sec = np.asarray(seconds, dtype=np.float64)
    raw = sec * tcps
    snapped = np.round(raw, 4)
    half_step = 0.5 * np.spacing(np.abs(sec).astype(np.float32)).astype(np.float64)
    out = np.where(np.abs(snapped / tcps - sec) <= half_step, snapped, raw)
    # Keep them strictly increasing whatever the snapping did.
    if len(out) > 1 and np.any(np.diff(out) <= 0):
        out = raw
    return out


# ---------------------------------------------------------------------------------------------
# Authoring in the output layer


def set_time_samples(pxr, attr, codes: np.ndarray, values) -> None:
    """Author ``values[k]`` at time code ``codes[k]`` on the stage attribute ``attr``, where
    ``attr.Set(values[k], codes[k])`` would: in the stage's current edit target.

    ``values``: one Gf value or Vt array per code, of the attribute's own value type (a Vt
    array of ``N`` elements iterates as ``N`` Gf values, so ``Vt.QuatfArray.FromNumpy`` of
    ``(N, 4)`` x, y, z, w rows is ``N`` quaternions). Codes are USD time codes on the stage's
    timeline; the edit target's layer offset maps them into its layer, as ``Set`` does.

    Why not ``attr.Set`` per sample: each call resolves the edit target, sends a change notice
    and has the stage process it, per sample (a long take has millions of samples). Here
    the samples are written at the Sdf level in one ``Sdf.ChangeBlock`` (one notice per
    attribute). The spec is the edit target's (:func:`_edit_target_spec`: inside
    a variant edit context that is a path like ``/Root{animation=walk}Hips.xformOp:orient``),
    so samples authored in a variant stay in that variant.
    """
    target = attr.GetStage().GetEditTarget()
    times = np.asarray(codes, dtype=np.float64).tolist()
    offset = target.GetMapFunction().timeOffset
    if not offset.IsIdentity():
        inverse = offset.GetInverse()  # stage time -> layer time, the arithmetic Usd uses
        times = [inverse * t for t in times]
    with pxr.Sdf.ChangeBlock():
        spec = _edit_target_spec(pxr, target, attr)
        for t, v in zip(times, values, strict=True):
            spec.SetTimeSample(t, v)


def _edit_target_spec(pxr, target, attr):
    """The attribute spec of stage attribute ``attr`` in edit target ``target``, created when
    missing as ``UsdAttribute.Set`` creates it: an ``over`` prim spec at the mapped prim path
    (``Sdf.CreatePrimInLayer``) holding an attribute spec with the attribute's type name,
    variability and custom flag (those of its schema definition or strongest spec)."""
    Sdf = pxr.Sdf
    path = target.MapToSpecPath(attr.GetPath())
    if path.isEmpty:
        raise OutputError(f"{attr.GetPath()}: the edit target does not map it into its layer")
    layer = target.GetLayer()
    spec = layer.GetAttributeAtPath(path)
    if spec:
        return spec
    type_name = attr.GetTypeName()
    if not type_name:
        raise OutputError(f"{attr.GetPath()}: no type name to author time samples with")
    prim_spec = Sdf.CreatePrimInLayer(layer, path.GetPrimPath())
    return Sdf.AttributeSpec(prim_spec, path.name, type_name, attr.GetVariability(), attr.IsCustom())


class _Author:
    def __init__(self, pxr, layer, doc: UsdDocument):
        self.pxr = pxr
        self.layer = layer
        self.doc = doc
        self.written: list[str] = []
        self.codes_min = np.inf
        self.codes_max = -np.inf

    def attribute(self, prim_path: str, name: str, type_name: str, uniform: bool = False):
        Sdf = self.pxr.Sdf
        prim_spec = Sdf.CreatePrimInLayer(self.layer, prim_path)
        path = Sdf.Path(prim_path).AppendProperty(name)
        spec = self.layer.GetAttributeAtPath(path)
        if spec is None:
            vt = Sdf.ValueTypeNames.Find(type_name)
            if not vt:
                raise OutputError(f"{path}: unknown value type {type_name!r}")
            spec = Sdf.AttributeSpec(prim_spec, name, vt,
                                     Sdf.VariabilityUniform if uniform else Sdf.VariabilityVarying)
        return spec

    def samples(self, prim_path: str, name: str, type_name: str, codes: np.ndarray, values: list):
        spec = self.attribute(prim_path, name, type_name)
        path = spec.path
        # One change notice for the attribute, not one per sample: ~4 µs a sample instead of
        # ~35 (a million samples took 36 s).
        with self.pxr.Sdf.ChangeBlock():
            for c in list(self.layer.ListTimeSamplesForPath(path)):
                self.layer.EraseTimeSample(path, c)
            for c, v in zip(np.asarray(codes, dtype=np.float64).tolist(), values):
                self.layer.SetTimeSample(path, c, v)
        self.written.append(str(path))
        if len(codes):
            self.codes_min = min(self.codes_min, float(codes[0]))
            self.codes_max = max(self.codes_max, float(codes[-1]))

    def op_order(self, prim_path: str, names: list[str]):
        spec = self.attribute(prim_path, "xformOpOrder", "token[]", uniform=True)
        spec.default = self.pxr.Vt.TokenArray(names)


# ---------------------------------------------------------------------------------------------
# Rotation ops from a resampled rotation


def _align(angles: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Shift a continuous angle sequence by whole turns so its first frame is nearest ``reference``."""
    shift = 2 * np.pi * np.round((reference - angles[0]) / (2 * np.pi))
    return angles + shift


def _euler_from_quats(op, q_op: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """Continuous op angles (radians, the op's sequence) for rotations ``q_op``, nearest the
    authored angles ``reference`` (the op's value at the first frame)."""
    if op.op_type in AXIS_OPS:
        axis = AXIS_OPS[op.op_type]
        q = Q.unflip(q_op)
        ang = np.unwrap(2 * np.arctan2(q[:, axis], q[:, 3]))[:, None]
        return _align(ang, reference)
    dec = E.decompose(q_op, op.order).angles
    twin = dec + np.array([np.pi, 0.0, np.pi])
    twin[:, 1] = np.pi - dec[:, 1]
    best = None
    for cand in (dec, twin):
        cand = _align(cand, reference)
        d = float(np.abs(cand[0] - reference).sum())
        if best is None or d < best[0] - 1e-12:
            best = (d, cand)
    return best[1]


def _op_values_from_rotation(op, q_op: np.ndarray, reference: np.ndarray) -> np.ndarray:
    if op.op_type == "orient":
        q = Q.unflip(q_op)
        return -q if float(np.dot(q[0], reference)) < 0 else q
    return _euler_from_quats(op, q_op, reference)


def _sandwich(ops, lo: int, hi: int, q: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``A⁻¹ · q · B⁻¹`` with A the ops before index ``lo`` and B those after ``hi``."""
    a = compose(ops[:lo], t) if lo > 0 else Q.identity((len(t),))
    b = compose(ops[hi + 1:], t) if hi + 1 < len(ops) else Q.identity((len(t),))
    return Q.normalize(Q.mul(Q.conj(a), Q.mul(q, Q.conj(b))), return_mask=True)[0]


def _at_written_times(src, track, tw: np.ndarray) -> np.ndarray:
    """The values to write at the written seconds ``tw``: the source curve itself there when
    the new track *is* the source curve at its frames (auto, or a plain lerp/slerp), so the
    snapping of time codes costs nothing; else the new track's own values."""
    if src is None:
        return track.values
    ref = src.evaluate(track.times)
    if track.rotation:
        same = _max_deviation(track.values, ref)[0] <= FAITHFUL_DEG
    else:
        scale = 1.0 + float(np.abs(ref).max()) if ref.size else 1.0
        same = bool(np.allclose(track.values, ref, rtol=0, atol=1e-6 * scale))
    if not same:
        return track.values
    out = src.evaluate(tw)
    return Q.unflip(Q.normalize(out, return_mask=True)[0]) if track.rotation else out


def _max_deviation(a: np.ndarray, b: np.ndarray) -> tuple[float, int]:
    ang = np.degrees(Q.angle(a, b))
    k = int(np.argmax(ang)) if len(ang) else 0
    return (float(ang[k]) if len(ang) else 0.0), k


# ---------------------------------------------------------------------------------------------
# Per prim


def _write_xform_prim(pxr, author: _Author, doc: UsdDocument, prim: str, chans: dict, opts: UsdWriteOptions,
                      notes: list[str]):
    any_ch = next(iter(chans.values()))
    stack = any_ch.source["stack"]
    ops = doc.xform_ops.get(prim, [])
    by_name = {e["name"]: e for e in stack}
    t = any_ch.track.times
    codes = time_codes(t, doc.tcps)
    tw = codes / doc.tcps  # the seconds that are written (after snapping)
    matrix_entry = next((e for e in stack if e["op_type"] == "transform" and e["animated"]), None)

    rot = chans.get("rotation")
    rot_plan = None  # (op index list, raw values per op) or write_orient plan
    if rot is not None:
        src = doc.original_tracks[("rotation", rot.where)]
        q_src = src.evaluate(tw)
        q_new = rot.track.values
        dev, k = _max_deviation(q_new, q_src)
        faithful = dev <= FAITHFUL_DEG
        q_use = q_src if faithful else q_new
        animated = [i for i, op in enumerate(ops) if op.animated]
        if opts.write_orient:
            rot_plan = ("orient", _orient_plan(prim, stack, ops, animated, q_use, tw))
        elif faithful:
            rot_plan = ("ops", {i: ops[i].raw_at(tw) for i in animated})
        else:
            if len(animated) != 1:
                names = ", ".join(ops[i].name for i in animated)
                raise UsageError(f"{prim}: {len(animated)} animated rotation ops ({names}) cannot be re-authored "
                                 "from one resampled rotation that differs from USD's curve (`method` slerp or "
                                 "lerp); use `method` auto or euler, or `write_orient`")
            i = animated[0]
            op = ops[i]
            q_op = _sandwich(ops, i, i, q_new, tw)
            if op.inverted:
                q_op = Q.conj(q_op)
            if op.op_type == "transform":
                rot_plan = ("ops", {i: ("rotation", q_op)})
            else:
                rot_plan = ("ops", {i: _op_values_from_rotation(op, q_op, op.raw_at(tw[:1])[0])})
            notes.append(f"{rot.where}: the resampled rotation ({rot.track.meta.get('evaluated', 'resampled')}) "
                         f"differs from USD's own curve of the authored op values by up to {dev:.4g}° "
                         f"(at {tw[k]:g} s); interpolating rotations cannot represent steps of 180° or more "
                         "between samples, `method` auto or euler keeps them")

    # translate / scale ops (and the transform op, which carries all three)
    for path in ("translation", "scale"):
        ch = chans.get(path)
        if ch is None:
            continue
        attr = ch.track.meta.get("usd_attributes", [None])[0]
        entry = by_name.get(attr)
        if entry is None or entry["op_type"] == "transform":
            continue
        values = _at_written_times(doc.original_tracks.get((path, ch.where)), ch.track, tw)
        author.samples(prim, entry["name"], entry["type_name"], codes,
                       _op_python_values(pxr, entry["op_type"], entry["type_name"], values))

    if rot_plan is not None and rot_plan[0] == "orient":
        plan = rot_plan[1]
        author.samples(prim, plan["name"], plan["type_name"], codes,
                       _op_python_values(pxr, "orient", plan["type_name"], plan["values"]))
        author.op_order(prim, plan["order"])
        notes.append(f"{prim}: {', '.join(plan['replaced'])} written as {plan['name']} (write_orient)")
    elif rot_plan is not None:
        for i, values in rot_plan[1].items():
            op = ops[i]
            if op.op_type == "transform":
                continue  # below, with translation and scale
            author.samples(prim, op.name, op.type_name, codes, _op_python_values(pxr, op.op_type, op.type_name, values))

    if matrix_entry is not None and any(c.track.meta.get("usd_attributes", [None])[0] == matrix_entry["name"]
                                        for c in chans.values()):
        _write_matrix_op(pxr, author, doc, prim, matrix_entry, ops, chans, rot_plan, codes, tw)


def _write_matrix_op(pxr, author, doc, prim, entry, ops, chans, rot_plan, codes, tw):
    """An animated transform op: USD's own matrices when every channel is the source curve, else T·R·S."""
    idx = entry["rotation_index"]
    op = ops[idx]
    src_m = lerp_samples(op.times, op.values, tw)
    t_src, q_src, s_src = matrix_trs(src_m)
    exact = True
    parts = {}
    for path, ref in (("translation", t_src), ("scale", s_src)):
        ch = chans.get(path)
        if ch is not None and ch.track.meta.get("usd_attributes", [None])[0] == entry["name"]:
            v = ch.track.values
            if not np.allclose(v, ref, rtol=1e-6, atol=1e-6 * (1 + np.abs(ref).max())):
                exact = False
            parts[path] = v
        else:
            parts[path] = ref
    q_op = q_src
    if rot_plan is not None and rot_plan[0] == "ops" and idx in rot_plan[1]:
        v = rot_plan[1][idx]
        if isinstance(v, tuple):
            exact, q_op = False, v[1]
    values = src_m if exact else trs_matrix(parts["translation"], q_op, parts["scale"])
    author.samples(prim, op.name, op.type_name, codes, _op_python_values(pxr, "transform", op.type_name, values))


def _orient_plan(prim, stack, ops, animated, q_use, tw) -> dict:
    """Replace the run of rotation ops holding the animated ones by one orient op."""
    if not animated:
        raise UsageError(f"{prim}: no animated rotation op to write as orient")
    rot_entries = [e for e in stack if "rotation_index" in e]
    first = next(e for e in rot_entries if e["rotation_index"] == animated[0])
    last = next(e for e in rot_entries if e["rotation_index"] == animated[-1])
    run = stack[first["index"]:last["index"] + 1]
    bad = [e["op_name"] for e in run if "rotation_index" not in e or e["op_type"] == "transform"]
    if bad:
        raise UsageError(f"{prim}: cannot write one orient op: {', '.join(bad)} sits among the animated rotation ops")
    lo, hi = run[0]["rotation_index"], run[-1]["rotation_index"]
    q = Q.unflip(_sandwich(ops, lo, hi, q_use, tw))
    precisions = {e["precision"] for e in run}
    prec = "double" if "double" in precisions else ("float" if "float" in precisions else "half")
    type_name = {"double": "quatd", "float": "quatf", "half": "quath"}[prec]
    suffix = first["name"].split(":", 2)[2] if first["name"].count(":") >= 2 else ""
    name = "xformOp:orient" + (f":{suffix}" if suffix else "")
    taken = {e["name"] for e in stack if e not in run}
    if name in taken:
        name = "xformOp:orient:tweenkit"
    order = [e["op_name"] for e in stack[:first["index"]]] + [name] + [e["op_name"] for e in stack[last["index"] + 1:]]
    return {"name": name, "type_name": type_name, "values": q, "order": order,
            "replaced": [e["op_name"] for e in run]}


def common_times(chans: list) -> list:
    """``chans`` on one set of key times, as one USD attribute (a transform op, a SkelAnimation
    array) holds them: unchanged when they share their times, else each track evaluated at the
    union of them all (``reduce`` keeps different keys per channel). Exact for LINEAR and STEP:
    a sample added on a segment lies on the curve USD interpolates, slerp or lerp or a hold."""
    times = [ch.track.times for ch in chans]
    if all(len(t) == len(times[0]) and np.array_equal(t, times[0]) for t in times[1:]):
        return chans
    union = np.unique(np.concatenate(times))
    out = []
    for ch in chans:
        tr = ch.track
        values = tr.evaluate(union)
        if tr.rotation:
            values = Q.unflip(Q.normalize(values, return_mask=True)[0])
        interpolation = "STEP" if tr.interpolation == "STEP" else "LINEAR"
        out.append(ch.with_track(Track(union, values, interpolation, tr.rotation, meta=dict(tr.meta))))
    return out


def _write_weights(pxr, author: _Author, doc: UsdDocument, prim: str, chans: list):
    """A SkelAnimation's ``blendShapeWeights`` from its meshes' ``weights`` channels, at their
    (common) times; blend shapes no channel covers keep the source curve there."""
    chans = common_times(chans)
    t = chans[0].track.times
    codes = time_codes(t, doc.tcps)
    attr = doc.stage.GetPrimAtPath(prim).GetAttribute("blendShapeWeights")
    names = [str(x) for x in (doc.stage.GetPrimAtPath(prim).GetAttribute("blendShapes").Get() or [])]
    src_codes = np.asarray(attr.GetTimeSamples(), dtype=np.float64)
    src = np.stack([np.asarray(attr.Get(c), dtype=np.float64) for c in src_codes])
    data = lerp_samples(src_codes / doc.tcps, src, codes / doc.tcps)
    for ch in chans:
        cols = [names.index(tok) for tok in ch.source["tokens"]]
        data[:, cols] = ch.track.values
    author.samples(prim, "blendShapeWeights", "float[]", codes,
                   [pxr.Vt.FloatArray.FromNumpy(np.ascontiguousarray(row, dtype=np.float32)) for row in data])


def _write_skel(pxr, author: _Author, doc: UsdDocument, prim: str, chans: list):
    by_attr: dict[str, list] = {}
    for ch in chans:
        by_attr.setdefault(ch.source["attr"], []).append(ch)
    for attr, group in by_attr.items():
        group = common_times(group)
        joints = group[0].source["joints"]
        t = group[0].track.times
        codes = time_codes(t, doc.tcps)
        tw = codes / doc.tcps
        width = group[0].track.values.shape[1]
        data = np.zeros((len(t), joints, width))
        have = set()
        for ch in group:
            if len(ch.track.times) != len(t) or not np.allclose(ch.track.times, t):
                raise OutputError(f"{doc.path}: {prim}.{attr}: joint channels of one SkelAnimation must share their "
                                  "frame times")
            data[:, ch.source["joint_index"]] = _at_written_times(
                doc.original_tracks.get((ch.path, ch.where)), ch.track, tw)
            have.add(ch.source["joint_index"])
        for j in range(joints):
            if j not in have:  # a joint channel that is not in the scene any more: the source curve
                src = next((tr for (p, w), tr in doc.original_tracks.items()
                            if w == f"{prim}.{attr}[{j}]"), None)
                if src is None:
                    raise OutputError(f"{prim}.{attr}: joint {j} has no channel")
                data[:, j] = src.evaluate(tw)
        author.samples(prim, attr, group[0].source["type_name"], codes,
                       _array_values(pxr, group[0].source["type_name"], data))


# ---------------------------------------------------------------------------------------------
# Layers and files


def _source_layers_note(pxr, doc: UsdDocument, written: list[str]) -> list[str]:
    """Which written attributes had their samples in a layer other than the root."""
    by_layer: dict[str, int] = {}
    root = doc.root_layer
    for p in written:
        attr = doc.stage.GetAttributeAtPath(p)
        if not attr:
            continue
        for spec in attr.GetPropertyStack(pxr.Usd.TimeCode.EarliestTime()):
            if spec.layer.GetNumTimeSamplesForPath(spec.path) > 0:
                if spec.layer != root:
                    by_layer[spec.layer.identifier] = by_layer.get(spec.layer.identifier, 0) + 1
                break
    return [f"{n} animated attribute(s) come from {ident} (a sublayer or referenced layer); the new samples are "
            "authored in the root layer as overrides, and that layer is unchanged" for ident, n in by_layer.items()]


def _is_relative(p: str) -> bool:
    return bool(p) and not os.path.isabs(p) and "://" not in p and not p.startswith("anon:")


def _reanchor(pxr, layer, src_dir: Path, dst_dir: Path, package: Path | None, absolute: bool):
    """Rewrite relative asset paths so they resolve from the output's folder (or absolutely)."""
    if package is None and not absolute and src_dir.resolve() == dst_dir.resolve():
        return

    def fix(p: str) -> str:
        if not _is_relative(p):
            return p
        outer, bracket, inner = p.partition("[")
        if package is not None:
            target = f"{package.resolve()}[{p}]"
            if absolute:
                return target
            return f"{os.path.relpath(package.resolve(), dst_dir.resolve())}[{p}]"
        full = os.path.normpath(os.path.join(str(src_dir.resolve()), outer))
        new = full if absolute else os.path.relpath(full, str(dst_dir.resolve()))
        if not absolute and not new.startswith("."):
            new = "./" + new
        return new + (bracket + inner if bracket else "")

    pxr.UsdUtils.ModifyAssetPaths(layer, fix)


@contextmanager
def private_dir(target: Path):
    """A private temporary folder for pxr's own file exports, always removed afterwards.

    It lives in the system's temporary folder, not next to the target: the target's
    folder only ever receives :func:`write_output`'s one temporary file.
    """
    try:
        work = Path(tempfile.mkdtemp(prefix="tweenkit-usd-"))
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: no temporary folder for USD's export "
                          f"({tempfile.gettempdir()}: {exc.strerror or exc})") from None
    try:
        yield work
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _failed(target: Path, doing: str, diag=None, exc=None, where: Path | None = None) -> OutputError:
    """One OutputError line: what failed, and the first thing USD said about it."""
    why = tf_error_text(exc) if exc is not None else (diag.poll().first_error() if diag is not None else None)
    place = f" (exporting to a temporary file in {tempfile.gettempdir()})" if where is not None else ""
    return OutputError(f"{target}: cannot write: {doing}{place}" + (f": {why}" if why else ""))


def _pxr_export(pxr, layer, path: Path, target: Path, diag, doing: str) -> None:
    """``layer.Export(path)``; a failure (full disk, ...) is one OutputError naming ``target``."""
    try:
        ok = layer.Export(str(path))
    except pxr.Tf.ErrorException as exc:
        raise _failed(target, doing, exc=exc, where=path) from None
    if not ok:
        raise _failed(target, doing, diag, where=path)


def _read_back(path: Path, target: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as exc:
        raise OutputError(f"{target}: cannot write: reading back USD's export failed: "
                          f"{exc.strerror or exc}") from None


def export_bytes(pxr, layer, target: Path, diag=None) -> bytes:
    """The layer's bytes in the target's format, made in memory or in a private temporary
    folder (never in the target's folder). ``.usda`` is ``ExportToString`` (the same
    bytes as ``Export``); other suffixes are exported by pxr to a file of that suffix
    (``.usd``: crate, pxr's default) and read back. Call inside
    :func:`~tweenkit.io.usd.diagnostics.captured` (``diag``)."""
    if target.suffix.lower() == ".usda":
        try:
            return layer.ExportToString().encode("utf-8")
        except pxr.Tf.ErrorException as exc:
            raise _failed(target, "USD could not export the layer", exc=exc) from None
    with private_dir(target) as work:
        tmp = work / ("layer" + target.suffix.lower())
        _pxr_export(pxr, layer, tmp, target, diag, "USD could not export the layer")
        return _read_back(tmp, target)


_CANNOT_WRITE = re.compile(r"^(.*?): cannot write: (.*)$", re.S)


def write_output(target: Path, data, *, sources=(), replace=None) -> list[Path]:
    """:func:`~tweenkit.io.files.atomic.write_atomically` of one file (``sources``, ``replace``: its
    guard's); its OutputError always names ``target`` (for some failures it names the
    temporary file, or no file at all)."""
    try:
        return write_atomically([(target, data)], sources=sources, replace=replace)
    except OutputError as exc:
        text = str(exc)
        m = _CANNOT_WRITE.match(text)
        if m and m.group(1) != str(target):
            text = f"{target}: cannot write: {m.group(2)}"
        elif not m and str(target) not in text:
            text = f"{target}: {text}"
        raise OutputError(text) from None


def _usdz_bytes(pxr, layer, doc: UsdDocument, target: Path, diag=None) -> bytes:
    """A .usdz: the input package's files with the new root layer, or a new package."""
    with private_dir(target) as work:
        pkg = work / "out.usdz"
        try:
            if doc.path.suffix.lower() == ".usdz":
                files = work / "files"
                files.mkdir()
                # every member's name is checked before anything is unpacked (usdz_package)
                members = unpack(pxr, doc.path, files)
                _pxr_export(pxr, layer, members[0].dest, target, diag, "USD could not export the root layer")
                writer = pxr.Sdf.ZipFileWriter.CreateNew(str(pkg))
                for m in members:
                    writer.AddFile(str(m.dest), m.name)
                if not writer.Save():
                    raise _failed(target, "USD could not write the package", diag, where=pkg)
            else:
                _reanchor(pxr, layer, doc.path.parent, work, None, absolute=True)
                root_file = work / (target.stem + ".usdc")
                _pxr_export(pxr, layer, root_file, target, diag, "USD could not export the root layer")
                if not pxr.UsdUtils.CreateNewUsdzPackage(pxr.Sdf.AssetPath(str(root_file)), str(pkg)):
                    raise _failed(target, "UsdUtils could not package the layer and its dependencies", diag,
                                  where=pkg)
        except pxr.Tf.ErrorException as exc:
            raise _failed(target, "cannot build the package", exc=exc, where=pkg) from None
        except OSError as exc:
            raise OutputError(f"{target}: cannot write: building the package in {work.parent} failed: "
                              f"{exc.strerror or exc}") from None
        return _read_back(pkg, target)


def _input_files(doc: UsdDocument) -> list[Path]:
    out = [doc.path]
    for layer in doc.stage.GetUsedLayers():
        if not layer.anonymous and layer.realPath:
            out.append(Path(layer.realPath.split("[")[0]))
    return out


def build_layer(scene: Scene, target: Path, options: UsdWriteOptions = USD_WRITE_DEFAULTS):
    """The output layer (anonymous, in memory) and the notes; nothing is written."""
    pxr = pxr_modules()
    doc = scene.document
    notes: list[str] = []
    src = doc.stage.Flatten() if options.flatten else doc.root_layer
    fmt = ".usda" if target.suffix.lower() == ".usda" else ".usdc"
    layer = pxr.Sdf.Layer.CreateAnonymous("tweenkit" + fmt)
    layer.TransferContent(src)
    if options.flatten:
        notes.append("the composed stage was flattened into one layer (flatten)")
    author = _Author(pxr, layer, doc)
    xform: dict[str, dict] = {}
    skel: dict[str, list] = {}
    weights: dict[str, list] = {}
    for anim in scene.animations:
        for ch in anim.channels:
            original = doc.original_tracks.get((ch.path, ch.where))
            if original is ch.track:
                continue  # not resampled: the samples in the layer stay as they are
            kind = ch.source.get("kind")
            if kind == "xform":
                xform.setdefault(ch.source["prim"], {})[ch.path] = ch
            elif kind == "skel":
                skel.setdefault(ch.source["prim"], []).append(ch)
            elif kind == "skel_weights":
                weights.setdefault(ch.source["prim"], []).append(ch)
            else:
                raise UsageError(f"{ch.where}: channel has no USD source to write back to")
    for prim, chans in xform.items():
        chans = dict(zip(chans, common_times(list(chans.values()))))
        _write_xform_prim(pxr, author, doc, prim, chans, options, notes)
    for prim, chans in skel.items():
        _write_skel(pxr, author, doc, prim, chans)
    for prim, chans in weights.items():
        _write_weights(pxr, author, doc, prim, chans)
    if not options.flatten:
        notes += _source_layers_note(pxr, doc, author.written)
    if not layer.HasTimeCodesPerSecond():
        layer.timeCodesPerSecond = doc.tcps
    if author.written:
        lo, hi = author.codes_min, author.codes_max
        if layer.HasStartTimeCode() and layer.HasEndTimeCode():
            s, e = sorted((layer.startTimeCode, layer.endTimeCode))
            if lo < s - 1e-9 or hi > e + 1e-9:
                notes.append(f"new samples span time codes {lo:g}–{hi:g}, beyond startTimeCode–endTimeCode "
                             f"{layer.startTimeCode:g}–{layer.endTimeCode:g}, which are kept as authored")
        else:
            layer.startTimeCode = lo
            layer.endTimeCode = hi
    return layer, notes


def write(scene: Scene, path, *, overwrite_inputs: bool = False, write_orient: bool = False,
          flatten: bool = False) -> WriteResult:
    """Write a USD-sourced scene to ``path`` (``.usda``/``.usdc``/``.usd``/``.usdz``), atomically."""
    target = Path(path)
    doc = scene.document
    if scene.format != "usd" or not isinstance(doc, UsdDocument):
        raise UsageError(f"{target}: writing USD needs a USD source; `tweenkit convert` converts glTF to USD")
    opts = UsdWriteOptions(bool(write_orient), bool(flatten))
    sources = _input_files(doc)
    guard_targets([target], sources=sources, replace=[doc.path] if overwrite_inputs else ())
    pxr = pxr_modules()
    with captured() as diag:  # USD's messages: one OutputError line or one note, never stderr
        try:
            layer, notes = build_layer(scene, target, opts)
            notes = list(dict.fromkeys(list(scene.notes) + notes))  # what the reader noticed, then the writer
            if target.suffix.lower() == ".usdz":
                data = _usdz_bytes(pxr, layer, doc, target, diag)
            else:
                if not opts.flatten:
                    package = doc.path if doc.path.suffix.lower() == ".usdz" else None
                    _reanchor(pxr, layer, doc.path.parent, target.parent if str(target.parent) else Path("."),
                              package, absolute=False)
                data = export_bytes(pxr, layer, target, diag)
        except pxr.Tf.ErrorException as exc:
            raise _failed(target, "USD failed while building the output", exc=exc) from None
    written = write_output(target, data, sources=sources, replace=[doc.path] if overwrite_inputs else ())
    return WriteResult(files=written, notes=notes + diag.notes(f"writing {target.name}"))
