"""USD writing: resampled samples against pxr's evaluation of the source, op types and precision,
write_orient, flatten, what survives, referenced layers, packages, atomicity and validation.

The oracle: pxr evaluates the *source* stage at each new frame's time code, and
pxr evaluates the *output* stage there too; the two rotations agree within
1e-3°. (Output and source share timeCodesPerSecond, so a time code means the
same second in both.)
"""
from __future__ import annotations

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

pxr = require_module("pxr")
from pxr import Sdf, Usd, UsdGeom, UsdSkel, UsdValidation  # noqa: E402
from test_usd_read import (  # noqa: E402
    EULER_SAMPLES,
    ORDERS,
    TOL_DEG,
    angle_deg,
    euler_stage,
    local_rotation,
    matrix_stage,
    new_stage,
    orient_stage,
    rotation_channel,
    skel_rotations,
    skel_stage,
    spin_stage,
    stack_stage,
)

import tweenkit as tk  # noqa: E402
from tweenkit.errors import OutputError, UsageError  # noqa: E402


def resample(path, out, fps=30.0, method="auto", **options):
    scene = tk.load(path)
    new, summary = tk.resample(scene, tk.ResampleOptions(fps=fps, method=method))
    result = tk.save(new, out, **options)
    return scene, new, result


def written_codes(stage, attr_path) -> list[float]:
    return list(stage.GetAttributeAtPath(attr_path).GetTimeSamples())


def validation_errors(path) -> list[str]:
    """Errors of every registered UsdValidation validator (usd-core 26.11's successor of
    UsdUtils.ComplianceChecker, which it no longer ships)."""
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [f"{e.GetName()}: {e.GetMessage()}" for e in errors
            if e.GetType() == UsdValidation.ValidationErrorType.Error]


CASES = ["orient", "matrix", "stack", "spin"] + [f"euler-{o}" for o in ORDERS]


def build(case, path, tcps=24.0):
    if case.startswith("euler-"):
        return euler_stage(path, case.split("-")[1], tcps=tcps)
    if case == "orient":
        return orient_stage(path, tcps)
    return {"matrix": matrix_stage, "stack": stack_stage, "spin": spin_stage}[case](path)


@pytest.mark.parametrize("case,method", [(c, "auto") for c in CASES] +
                         [(c, "euler") for c in CASES if c not in ("orient", "matrix")])
def test_resampled_frames_are_pxrs_evaluation_of_the_source(tmp_path, case, method):
    # --method euler on an Euler op is the authored angles interpolated as they are: USD's curve.
    src = tmp_path / "src.usda"
    prim = build(case, src)
    out = tmp_path / "out.usda"
    scene, new, result = resample(src, out, fps=30, method=method)
    s_src, s_out = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    ch = rotation_channel(new, prim)
    codes = ch.track.times * 24.0
    attr = ch.where.split(".", 1)[1]
    got = written_codes(s_out, f"{prim}.{attr}")
    assert np.allclose(got, codes, atol=1e-3)  # every new frame is a sample, in 24 tcps codes
    assert angle_deg(local_rotation(s_out, prim, got), local_rotation(s_src, prim, got)).max() < TOL_DEG
    assert validation_errors(out) == []


@pytest.mark.parametrize("tcps", [24.0, 30.0])
def test_frames_are_time_codes_in_the_stage_rate(tmp_path, tcps):
    src = tmp_path / "src.usda"
    prim = euler_stage(src, "XYZ", tcps=tcps)
    out = tmp_path / "out.usdc"
    resample(src, out, fps=12)
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == tcps
    codes = written_codes(stage, f"{prim}.xformOp:rotateXYZ")
    end = max(EULER_SAMPLES)
    expected = np.append(np.arange(0, end / tcps - 1e-9, 1 / 12) * tcps, end)
    assert np.allclose(codes, expected, atol=1e-4)
    assert stage.GetStartTimeCode() == 0 and stage.GetEndTimeCode() == pytest.approx(end)
    s_src = Usd.Stage.Open(str(src))
    assert angle_deg(local_rotation(stage, prim, codes), local_rotation(s_src, prim, codes)).max() < TOL_DEG


def test_skel_animation_frames_are_pxrs_evaluation(tmp_path):
    src = tmp_path / "skel.usda"
    anim = skel_stage(src)
    out = tmp_path / "skel_30.usda"
    resample(src, out, fps=30)
    s_src, s_out = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    rot = UsdSkel.Animation(s_out.GetPrimAtPath(anim)).GetRotationsAttr()
    codes = rot.GetTimeSamples()
    assert len(codes) == len(np.arange(1 / 24, 20 / 24, 1 / 30)) + 1
    assert str(rot.GetTypeName()) == "quatf[]"
    a, b = skel_rotations(s_out, anim, codes), skel_rotations(s_src, anim, codes)
    assert angle_deg(a.reshape(-1, 4), b.reshape(-1, 4)).max() < TOL_DEG
    tr = UsdSkel.Animation(s_out.GetPrimAtPath(anim)).GetTranslationsAttr()
    assert np.allclose(np.array(tr.Get(codes[-1])), np.array(
        UsdSkel.Animation(s_src.GetPrimAtPath(anim)).GetTranslationsAttr().Get(codes[-1])), atol=1e-6)
    assert validation_errors(out) == []


def test_full_spin_survives_and_the_angles_keep_going(tmp_path):
    src = tmp_path / "spin.usda"
    prim = spin_stage(src, degrees=1440.0, end_code=192)
    out = tmp_path / "spin_30.usda"
    resample(src, out, fps=30)
    stage = Usd.Stage.Open(str(out))
    attr = stage.GetAttributeAtPath(f"{prim}.xformOp:rotateZ:spin")
    values = [attr.Get(c) for c in attr.GetTimeSamples()]
    assert values[0] == 0 and values[-1] == pytest.approx(1440) and np.all(np.diff(values) > 0)


def test_slerp_on_a_spin_is_noted_and_the_report_shows_it(tmp_path):
    src = tmp_path / "spin.usda"
    spin_stage(src)
    out = tmp_path / "spin_slerp.usda"
    scene, new, result = resample(src, out, method="slerp")
    assert any("differs from USD's own curve" in n and "180" in n for n in result.notes)
    report = tk.measure(scene, tk.load(out))
    assert report.summary["max_angle_deg"] > 170  # never silent


def test_slerp_on_several_animated_rotation_ops_is_refused(tmp_path):
    src = tmp_path / "stack.usda"
    stack_stage(src)
    scene = tk.load(src)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30, method="slerp"))
    with pytest.raises(UsageError, match="2 animated rotation ops"):
        tk.save(new, tmp_path / "out.usda")
    assert not (tmp_path / "out.usda").exists()


@pytest.mark.parametrize("precision,type_name", [("float", "float3"), ("double", "double3"), ("half", "half3")])
def test_op_types_precision_and_order_are_kept(tmp_path, precision, type_name):
    src = tmp_path / "src.usda"
    prim = euler_stage(src, "YXZ", precision=precision)
    out = tmp_path / "out.usda"
    resample(src, out, method="slerp")  # solved from the resampled rotation, still in the op's order
    s_src, s_out = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    p_src, p_out = s_src.GetPrimAtPath(prim), s_out.GetPrimAtPath(prim)
    assert str(p_out.GetAttribute("xformOp:rotateYXZ").GetTypeName()) == type_name
    assert list(p_out.GetAttribute("xformOpOrder").Get()) == list(p_src.GetAttribute("xformOpOrder").Get())


def test_slerp_euler_angles_are_continuous_in_the_ops_order(tmp_path):
    src = tmp_path / "src.usda"
    prim = euler_stage(src, "XYZ")
    out = tmp_path / "out.usda"
    scene, new, _ = resample(src, out, method="slerp")
    stage = Usd.Stage.Open(str(out))
    attr = stage.GetAttributeAtPath(f"{prim}.xformOp:rotateXYZ")
    codes = attr.GetTimeSamples()
    vals = np.array([attr.Get(c) for c in codes])
    assert np.abs(np.diff(vals, axis=0)).max() < 90  # unwrapped, no 360° jumps
    ch = rotation_channel(new, prim)
    assert angle_deg(local_rotation(stage, prim, codes), ch.track.values).max() < TOL_DEG


@pytest.mark.parametrize("case", ["euler-ZXY", "stack", "spin"])
def test_write_orient_replaces_the_euler_ops(tmp_path, case):
    src = tmp_path / "src.usda"
    prim = build(case, src)
    out = tmp_path / "out.usda"
    scene, new, result = resample(src, out, write_orient=True)
    s_src, s_out = Usd.Stage.Open(str(src)), Usd.Stage.Open(str(out))
    order = [str(o) for o in s_out.GetPrimAtPath(prim).GetAttribute("xformOpOrder").Get()]
    assert any(o.startswith("xformOp:orient") for o in order)
    assert not any(o.split(":")[1].startswith("rotate") for o in order if "tilt" not in o)
    codes = s_out.GetAttributeAtPath(f"{prim}.{next(o for o in order if 'orient' in o)}").GetTimeSamples()
    assert angle_deg(local_rotation(s_out, prim, codes), local_rotation(s_src, prim, codes)).max() < TOL_DEG
    assert any("write_orient" in n for n in result.notes)
    assert validation_errors(out) == []


def test_everything_else_survives(tmp_path):
    src = tmp_path / "src.usda"
    prim = euler_stage(src, "XYZ")
    stage = Usd.Stage.Open(str(src))
    stage.GetRootLayer().customLayerData = {"studio": "tweenkit-test"}
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Arm/Geo")
    mesh.CreatePointsAttr([(0, 0, 0), (1, 0, 0), (0, 1, 0)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    vis = mesh.CreateVisibilityAttr()
    vis.Set("inherited", 0)
    vis.Set("invisible", 7)
    custom = stage.GetPrimAtPath(prim).CreateAttribute("userProperties:note", Sdf.ValueTypeNames.String)
    custom.Set("keep me")
    stage.GetRootLayer().Save()
    out = tmp_path / "out.usda"
    resample(src, out)
    a, b = Sdf.Layer.FindOrOpen(str(src)), Sdf.Layer.FindOrOpen(str(out))
    assert b.customLayerData == {"studio": "tweenkit-test"} and b.defaultPrim == "Root"
    s = Usd.Stage.Open(b)
    assert list(s.GetPrimAtPath("/Root/Arm/Geo").GetAttribute("points").Get()) == [(0, 0, 0), (1, 0, 0), (0, 1, 0)]
    assert s.GetAttributeAtPath("/Root/Arm/Geo.visibility").GetTimeSamples() == [0, 7]
    assert s.GetAttributeAtPath(f"{prim}.userProperties:note").Get() == "keep me"
    assert s.GetAttributeAtPath(f"{prim}.xformOp:translate").Get() == (0, 1, 0)
    s_a = Usd.Stage.Open(a)
    assert {str(p.GetPath()) for p in s.Traverse()} == {str(p.GetPath()) for p in s_a.Traverse()}


def test_start_end_authored_from_frames_or_kept(tmp_path):
    src = tmp_path / "src.usda"
    prim = spin_stage(src, end_code=30)
    Sdf.Layer.FindOrOpen(str(src)).ClearStartTimeCode()
    out = tmp_path / "out.usda"
    resample(src, out)
    lay = Sdf.Layer.FindOrOpen(str(out))
    assert lay.startTimeCode == 0 and lay.endTimeCode == 30
    # Authored and wider: kept.
    src2 = tmp_path / "src2.usda"
    stage = new_stage(src2, start=-10, end=100)
    op = UsdGeom.Xform.Define(stage, "/Root/W").AddRotateZOp()
    op.Set(0.0, 0)
    op.Set(90.0, 24)
    stage.Save()
    resample(src2, tmp_path / "out2.usda")
    lay = Sdf.Layer.FindOrOpen(str(tmp_path / "out2.usda"))
    assert (lay.startTimeCode, lay.endTimeCode) == (-10, 100)
    assert prim


def test_animation_in_a_referenced_layer_is_overridden_in_the_root(tmp_path):
    anim = tmp_path / "assets" / "anim.usda"
    anim.parent.mkdir()
    prim = euler_stage(anim, "XYZ")
    before = anim.read_bytes()
    shot = tmp_path / "shot.usda"
    stage = new_stage(shot)
    stage.GetRootLayer().subLayerPaths.append("./assets/anim.usda")
    stage.Save()
    outdir = tmp_path / "out"
    outdir.mkdir()
    out = outdir / "shot_30.usda"
    scene, new, result = resample(shot, out)
    assert any("anim.usda" in n and "overrides" in n for n in result.notes)
    assert anim.read_bytes() == before
    lay = Sdf.Layer.FindOrOpen(str(out))
    assert lay.subLayerPaths[0] == "../assets/anim.usda"  # re-anchored for the new folder
    s_out, s_src = Usd.Stage.Open(str(out)), Usd.Stage.Open(str(shot))
    codes = s_out.GetAttributeAtPath(f"{prim}.xformOp:rotateXYZ").GetTimeSamples()
    assert lay.GetAttributeAtPath(f"{prim}.xformOp:rotateXYZ") is not None  # authored in the root
    assert angle_deg(local_rotation(s_out, prim, codes), local_rotation(s_src, prim, codes)).max() < TOL_DEG


def test_flatten_writes_one_layer(tmp_path):
    anim = tmp_path / "anim.usda"
    prim = euler_stage(anim, "XYZ")
    shot = tmp_path / "shot.usda"
    stage = new_stage(shot)
    stage.GetRootLayer().subLayerPaths.append("./anim.usda")
    stage.Save()
    out = tmp_path / "flat.usda"
    scene, new, result = resample(shot, out, flatten=True)
    lay = Sdf.Layer.FindOrOpen(str(out))
    assert list(lay.subLayerPaths) == [] and any("flattened" in n for n in result.notes)
    s_out, s_src = Usd.Stage.Open(str(out)), Usd.Stage.Open(str(shot))
    codes = s_out.GetAttributeAtPath(f"{prim}.xformOp:rotateXYZ").GetTimeSamples()
    assert angle_deg(local_rotation(s_out, prim, codes), local_rotation(s_src, prim, codes)).max() < TOL_DEG


@pytest.mark.parametrize("src_ext", [".usda", ".usdz"])
def test_usdz_output(tmp_path, src_ext):
    src = tmp_path / "src.usda"
    prim = euler_stage(src, "ZYX")
    if src_ext == ".usdz":
        from pxr import UsdUtils

        packaged = tmp_path / "src.usdz"
        assert UsdUtils.CreateNewUsdzPackage(Sdf.AssetPath(str(src)), str(packaged))
        src = packaged
    out = tmp_path / "out" / "o.usdz"
    out.parent.mkdir()
    resample(src, out)
    s_out, s_src = Usd.Stage.Open(str(out)), Usd.Stage.Open(str(src))
    codes = s_out.GetAttributeAtPath(f"{prim}.xformOp:rotateZYX").GetTimeSamples()
    assert len(codes) > len(EULER_SAMPLES)
    assert angle_deg(local_rotation(s_out, prim, codes), local_rotation(s_src, prim, codes)).max() < TOL_DEG
    assert validation_errors(out) == []


def test_output_is_atomic_and_inputs_are_protected(tmp_path):
    src = tmp_path / "src.usda"
    euler_stage(src, "XYZ")
    scene = tk.load(src)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=30))
    (tmp_path / "afile").write_text("x")  # a file where a folder would be made
    with pytest.raises(OutputError):
        tk.save(new, tmp_path / "afile" / "out.usda")
    made = tk.save(new, tmp_path / "missing" / "sub" / "out.usda").files  # missing folders are made
    assert made == [tmp_path / "missing" / "sub" / "out.usda"]
    before = src.read_bytes()
    with pytest.raises(UsageError, match="refusing to overwrite"):
        tk.save(new, src)
    assert src.read_bytes() == before
    tk.save(new, src, overwrite_inputs=True)  # --in-place
    assert src.read_bytes() != before and len(tk.load(src).animations[0].channels[0].track.times) > 5
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "missing", "src.usda"]  # no temporaries left


def test_usd_output_needs_a_usd_source(tmp_path):
    from helpers import ROOT

    scene = tk.load(ROOT / "samples" / "tank.gltf")
    with pytest.raises(UsageError, match="convert"):
        tk.save(scene, tmp_path / "tank.usda")


def test_unselected_animations_keep_their_samples(tmp_path):
    src = tmp_path / "skel.usda"
    anim = skel_stage(src)
    stage = Usd.Stage.Open(str(src))
    op = UsdGeom.Xform.Define(stage, "/Root/Prop").AddRotateXOp()
    op.Set(0.0, 0)
    op.Set(45.0, 12)
    stage.GetRootLayer().Save()
    scene = tk.load(src)
    new, summary = tk.resample(scene, tk.ResampleOptions(fps=30, animations=("xformOps",)))
    out = tmp_path / "out.usda"
    tk.save(new, out)
    s_out = Usd.Stage.Open(str(out))
    assert UsdSkel.Animation(s_out.GetPrimAtPath(anim)).GetRotationsAttr().GetTimeSamples() == [1, 9, 20]
    assert len(s_out.GetAttributeAtPath("/Root/Prop.xformOp:rotateX").GetTimeSamples()) == 16


def test_package_assets_stay_reachable_from_a_plain_layer(tmp_path):
    """A .usdz input written as .usda elsewhere: its textures are re-anchored into the package."""
    from helpers import CORPUS
    from pxr import UsdUtils

    src = CORPUS / "usd" / "usdwg-CesiumMan" / "CesiumMan.usdz"
    out = tmp_path / "deep" / "cesium_30.usda"
    out.parent.mkdir()
    resample(src, out)
    layers, assets, unresolved = UsdUtils.ComputeAllDependencies(Sdf.AssetPath(str(out)))
    assert unresolved == [] and any("CesiumMan.usdz[" in a for a in assets)


def test_time_codes_bring_every_key_back_within_half_a_float32_step():
    """BrainStem's key at 591.99934387 / 24 s was snapped to code 591.9993, a whole float32
    step off its time; frame times with float32 noise still snap to whole frames."""
    from tweenkit.io.usd.write import time_codes

    t = np.array([0.0, 1 / 3, 2 / 3, 1.0, 100.0 / 30, 591.99934387 / 24, 12345.6789 / 24], dtype=np.float32)
    for tcps in (24.0, 30.0, 60.0):
        codes = time_codes(t.astype(np.float64), tcps)
        back = codes / tcps
        assert np.all(np.abs(back - t) <= 0.5 * np.spacing(t)), tcps
        assert np.array_equal(back.astype(np.float32), t)
    codes = time_codes(t.astype(np.float64), 30.0)
    assert codes[:5].tolist() == [0.0, 10.0, 20.0, 30.0, 100.0]  # float32 noise snapped
    assert time_codes(t.astype(np.float64), 24.0)[5] != 591.9993
