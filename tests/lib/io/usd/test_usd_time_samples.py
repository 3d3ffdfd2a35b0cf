"""usd_write.set_time_samples, the batched time-sample writer of ``convert``: the same layer as
``UsdAttribute.Set`` per sample, in whatever edit target the stage has (a clip's variant, a
sublayer with a time offset), for every value type convert writes.

The oracle is pxr itself: two identical stages, one authored with ``attr.Set(value, code)`` per
sample, one with ``set_time_samples``; their layers' ``ExportToString`` must be the same text.
"""
from __future__ import annotations

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from gltf_builder import Builder, quats_about_y  # noqa: E402
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

from tweenkit.io.usd.stage import pxr_modules  # noqa: E402
from tweenkit.io.usd.write import set_time_samples  # noqa: E402
from tweenkit.pipelines.convert import convert  # noqa: E402

PXR = pxr_modules()  # the namespace set_time_samples takes
FRAMES, JOINTS, SHAPES = 9, 3, 2
#: Time codes as convert makes them: uneven, with four-decimal snapping and one long fraction.
CODES = np.array([0.0, 1.0, 2.5, 3.0416666666666665, 4.0, 6.75, 7.0, 8.5, 12.0])


def _rows(seed: int, shape) -> np.ndarray:
    return np.random.default_rng(seed).normal(size=shape)


def _unit(q: np.ndarray) -> np.ndarray:
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


#: Per attribute: (x, y, z, w) quaternions, vectors, joint arrays and blend-shape weights.
ORIENT = _unit(_rows(1, (FRAMES, 4))).astype(np.float32)
TRANSLATE = _rows(2, (FRAMES, 3)).astype(np.float32)
SCALE = (1 + 0.1 * _rows(3, (FRAMES, 3))).astype(np.float32)
JOINT_ROT = _unit(_rows(4, (FRAMES, JOINTS, 4))).astype(np.float32)
JOINT_TRA = _rows(5, (FRAMES, JOINTS, 3)).astype(np.float32)
JOINT_SCA = (1 + 0.1 * _rows(6, (FRAMES, JOINTS, 3))).astype(np.float16)
WEIGHTS = np.abs(_rows(7, (FRAMES, SHAPES))).astype(np.float32)


def _gf_quat(q) -> Gf.Quatf:
    return Gf.Quatf(float(q[3]), Gf.Vec3f(*map(float, q[:3])))  # Gf is real-first


def _stage():
    """``/Root`` (with the variant set ``animation``: ``walk``, ``run``) holding an Xform ``Hips``
    whose ops are authored outside the variants (as convert's rest values are) and a
    SkelAnimation ``Anim`` whose attributes have no spec yet (only their schema definition)."""
    stage = Usd.Stage.CreateInMemory()
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    hips = UsdGeom.Xform.Define(stage, "/Root/Hips")
    ops = {"translate": hips.AddTranslateOp(UsdGeom.XformOp.PrecisionFloat),
           "orient": hips.AddOrientOp(UsdGeom.XformOp.PrecisionFloat),
           "scale": hips.AddScaleOp(UsdGeom.XformOp.PrecisionFloat)}
    anim = UsdSkel.Animation.Define(stage, "/Root/Anim")
    vset = root.GetPrim().GetVariantSets().AddVariantSet("animation")
    for name in ("walk", "run"):
        vset.AddVariant(name)
    vset.SetVariantSelection("walk")
    attrs = {name: op.GetAttr() for name, op in ops.items()}
    attrs.update(rotations=anim.GetRotationsAttr(), translations=anim.GetTranslationsAttr(),
                 scales=anim.GetScalesAttr(), weights=anim.GetBlendShapeWeightsAttr())
    return stage, vset, attrs


def _vec3f(v) -> Gf.Vec3f:
    return Gf.Vec3f(*map(float, v))


#: attribute -> (its samples one Gf / Vt value at a time, built as convert built them before
#: set_time_samples; the same samples as set_time_samples takes them, from numpy rows).
#: Vt quaternion arrays take x, y, z, w rows (Gf stores the imaginary part first).
SAMPLES = {
    "orient": ([_gf_quat(q) for q in ORIENT], Vt.QuatfArray.FromNumpy(ORIENT)),
    "translate": ([_vec3f(v) for v in TRANSLATE], Vt.Vec3fArray.FromNumpy(TRANSLATE)),
    "scale": ([_vec3f(v) for v in SCALE], Vt.Vec3fArray.FromNumpy(SCALE)),
    "rotations": ([Vt.QuatfArray([_gf_quat(q) for q in f]) for f in JOINT_ROT],
                  [Vt.QuatfArray.FromNumpy(f) for f in JOINT_ROT]),
    "translations": ([Vt.Vec3fArray([_vec3f(v) for v in f]) for f in JOINT_TRA],
                     [Vt.Vec3fArray.FromNumpy(f) for f in JOINT_TRA]),
    "scales": ([Vt.Vec3hArray([Gf.Vec3h(*map(float, v)) for v in f]) for f in JOINT_SCA],
               [Vt.Vec3hArray.FromNumpy(f) for f in JOINT_SCA]),
    "weights": ([Vt.FloatArray([float(w) for w in f]) for f in WEIGHTS],
                [Vt.FloatArray.FromNumpy(f) for f in WEIGHTS]),
}


def _per_sample(attrs) -> None:
    """The reference: ``attr.Set`` once per sample."""
    for name, (values, _) in SAMPLES.items():
        for c, v in zip(CODES.tolist(), values):
            assert attrs[name].Set(v, c)


def _batched(attrs) -> None:
    for name, (_, values) in SAMPLES.items():
        set_time_samples(PXR, attrs[name], CODES, values)


def test_in_a_variant_it_writes_the_layer_attr_set_writes():
    ref_stage, ref_vset, ref = _stage()
    with ref_vset.GetVariantEditContext():
        _per_sample(ref)
    stage, vset, attrs = _stage()
    with vset.GetVariantEditContext():
        _batched(attrs)
    assert stage.GetRootLayer().ExportToString() == ref_stage.GetRootLayer().ExportToString()


def test_in_a_variant_the_samples_are_the_variants_and_nowhere_else():
    """Fails when the edit target is ignored (cb8e634 wrote at the prim's plain path)."""
    stage, vset, attrs = _stage()
    with vset.GetVariantEditContext():
        _batched(attrs)
    layer = stage.GetRootLayer()
    for name, attr in attrs.items():
        plain = layer.GetAttributeAtPath(attr.GetPath())
        assert plain is None or not plain.HasInfo("timeSamples"), name
        inside = layer.GetAttributeAtPath(f"/Root{{animation=walk}}{attr.GetPath().pathString[len('/Root/'):]}")
        assert inside is not None and list(inside.ListTimeSamples()) == CODES.tolist(), name
    # Composed: the selected variant plays the samples, the other one none of them.
    assert attrs["orient"].GetTimeSamples() == CODES.tolist()
    got = attrs["orient"].Get(Usd.TimeCode(CODES[3]))
    assert np.allclose([*got.GetImaginary(), got.GetReal()], ORIENT[3])
    vset.SetVariantSelection("run")
    assert all(a.GetNumTimeSamples() == 0 for a in attrs.values())


def test_in_the_root_layer_it_writes_the_layer_attr_set_writes():
    ref_stage, _, ref = _stage()
    _per_sample(ref)
    stage, _, attrs = _stage()
    _batched(attrs)
    assert stage.GetRootLayer().ExportToString() == ref_stage.GetRootLayer().ExportToString()


def test_an_edit_target_with_a_time_offset_maps_the_codes_as_attr_set_does():
    """A sublayer at offset 10, scale 2: stage code c is layer time (c - 10) / 2."""
    texts = []
    for author in ("set", "batched"):
        sub = Sdf.Layer.CreateAnonymous("sub.usda")
        stage = Usd.Stage.CreateInMemory()
        stage.GetRootLayer().subLayerPaths.append(sub.identifier)
        stage.GetRootLayer().subLayerOffsets[0] = Sdf.LayerOffset(10.0, 2.0)
        attr = UsdGeom.Xform.Define(stage, "/A").AddTranslateOp(UsdGeom.XformOp.PrecisionFloat).GetAttr()
        stage.SetEditTarget(stage.GetEditTargetForLocalLayer(sub))
        if author == "set":
            for c, v in zip(CODES.tolist(), TRANSLATE):
                attr.Set(Gf.Vec3f(*map(float, v)), c)
        else:
            set_time_samples(PXR, attr, CODES, Vt.Vec3fArray.FromNumpy(TRANSLATE))
        assert np.allclose(attr.GetTimeSamples(), CODES, rtol=0, atol=1e-12)  # back on the stage's codes
        assert not stage.GetRootLayer().GetAttributeAtPath("/A.xformOp:translate").HasInfo("timeSamples")
        texts.append(sub.ExportToString())
    assert texts[0] == texts[1]
    assert "-5: (" in texts[1]  # stage code 0 -> layer time -5


def test_one_value_per_code_or_an_error():
    stage, _, attrs = _stage()
    with pytest.raises(ValueError):
        set_time_samples(PXR, attrs["translate"], CODES, Vt.Vec3fArray.FromNumpy(TRANSLATE[:-1]))


def _two_clips(tmp_path):
    """A node ``arm`` and two animations: ``wave`` (rotation) and ``slide`` (translation and
    rotation), so convert writes the variant set ``animation``."""
    b = Builder()
    b.node(name="arm")
    t = b.accessor(np.array([0.0, 0.5, 1.0]), minmax=True)
    wave = b.accessor(quats_about_y([0.0, 45.0, 90.0]))
    back = b.accessor(quats_about_y([90.0, 30.0, 0.0]))
    move = b.accessor(np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0]]))
    b.animation([(0, "rotation", t, wave, "LINEAR")], name="wave")
    b.animation([(0, "translation", t, move, "LINEAR"), (0, "rotation", t, back, "LINEAR")], name="slide")
    return b.write(tmp_path / "clips.gltf")


def test_convert_writes_each_clips_samples_inside_its_variant(tmp_path):
    convert(_two_clips(tmp_path), tmp_path / "clips.usda")
    layer = Sdf.Layer.FindOrOpen(str(tmp_path / "clips.usda"))
    codes = [0.0, 12.0, 24.0]  # 24 time codes per second
    assert not layer.GetAttributeAtPath("/Root/arm.xformOp:orient").HasInfo("timeSamples")
    for variant, ops in (("wave", ["xformOp:orient"]), ("slide", ["xformOp:orient", "xformOp:translate"])):
        for op in ops:
            spec = layer.GetAttributeAtPath(f"/Root{{animation={variant}}}arm.{op}")
            assert list(spec.ListTimeSamples()) == codes, (variant, op)
    stage = Usd.Stage.Open(layer)
    orient = stage.GetPrimAtPath("/Root/arm").GetAttribute("xformOp:orient")
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("animation")
    for variant, degrees in (("wave", 90.0), ("slide", 0.0)):
        vset.SetVariantSelection(variant)
        q = orient.Get(Usd.TimeCode(24.0))
        assert np.allclose([*q.GetImaginary(), q.GetReal()], quats_about_y([degrees])[0], atol=1e-6)
