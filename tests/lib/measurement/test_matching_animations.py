"""Issue 27 §4: animations meet by name; by index only where both are unnamed and both files hold
as many; what meets nothing is listed and exits 1; a stage's Xform samples and SkelAnimation
meet the one glTF animation ``convert`` merged them into, channel for channel."""
from __future__ import annotations

import json
import shutil
import struct

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from helpers import CORPUS, require_module, run_cli

import tweenkit as tk
from tweenkit.measurement.matching import match_animations, unmatched_animations


def _glb_json(path, edit):
    """Rewrite the JSON chunk of the GLB at ``path`` with ``edit(doc)`` applied (the BIN chunk kept)."""
    raw = path.read_bytes()
    (js_len,) = struct.unpack_from("<I", raw, 12)
    doc = json.loads(raw[20:20 + js_len])
    edit(doc)
    js = json.dumps(doc).encode()
    js += b" " * (-len(js) % 4)
    body = struct.pack("<II", len(js), 0x4E4F534A) + js + raw[20 + js_len:]
    path.write_bytes(struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body)


@pytest.fixture
def robots(tmp_path):
    """robot.glb (14 named clips) and a copy without its first, Robot_Dance."""
    ref = tmp_path / "robot.glb"
    shutil.copy(CORPUS / "gltf" / "Robot" / "robot.glb", ref)
    cand = tmp_path / "robot_without_dance.glb"
    shutil.copy(ref, cand)
    _glb_json(cand, lambda doc: doc["animations"].pop(0))
    return ref, cand


def test_a_removed_clip_is_unmatched_not_measured_against_the_next(robots):
    ref, cand = (tk.load(p) for p in robots)
    pairs = match_animations(ref, cand)
    assert all(b is None or a.name == b.name for a, b in pairs)
    assert [a.name for a, b in pairs if b is None] == ["Robot_Dance"]
    report = tk.measure(ref, cand, skinned=False)
    assert "Robot_Dance" not in {c.animation for c in report.channels}
    assert report.summary["max_angle_deg"] == 0.0          # every other clip against itself
    assert [(u["side"], u["animation"], u["index"]) for u in report.unmatched_animations] == \
        [("reference", "Robot_Dance", 0)]
    assert report.summary["unmatched_animations"] == 1
    assert {u["animation"] for u in report.unmatched} == {"Robot_Dance"}


@pytest.mark.parametrize("fmt", ["text", "json", "csv", "markdown"])
def test_compare_lists_the_unmatched_animation_and_exits_1(robots, capsys, fmt):
    code, out, err = run_cli(capsys, "compare", *robots, "--format", fmt)
    assert code == 1, err
    assert ("Robot\\_Dance" if fmt == "markdown" else "Robot_Dance") in out   # markdown escapes _
    if fmt == "markdown":
        assert "## Animations without a counterpart" in out
    if fmt == "text":
        assert "unmatched: reference animation Robot_Dance (#0" in out
    if fmt == "json":
        data = json.loads(out)
        assert data["summary"]["unmatched_animations"] == 1
        assert data["unmatched_animations"][0]["animation"] == "Robot_Dance"
        assert data["unmatched_animations"][0]["channels"] > 0
    # All its channels' nodes ignored: the animation is too, and nothing else is unmatched.
    code, out, err = run_cli(capsys, "compare", *robots, "--format", "json", "--ignore-unmatched", "*")
    assert code == 0, err
    assert json.loads(out)["unmatched_animations"][0]["ignored"] is True


def _clips(tmp_path, name, names):
    b = Builder()
    b.node(name="n")
    t = b.accessor(np.array([0.0, 1.0]), minmax=True)
    for k, nm in enumerate(names):
        b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 10 * (k + 1)])), "LINEAR")], name=nm)
        if nm is None:
            del b.doc["animations"][-1]["name"]
    return tk.load(b.write(tmp_path / name))


def test_index_pairs_only_unnamed_clips_of_files_as_long(tmp_path):
    two = _clips(tmp_path, "two.gltf", [None, None])
    assert [(a.index, b.index) for a, b in match_animations(two, _clips(tmp_path, "b.gltf", [None, None]))] == \
        [(0, 0), (1, 1)]
    # One fewer: no index is trusted.
    assert [b for _, b in match_animations(two, _clips(tmp_path, "c.gltf", [None]))] == [None, None]
    # A named clip never meets an unnamed one by index, nor a stranger's name.
    pairs = match_animations(_clips(tmp_path, "d.gltf", ["walk", None]), _clips(tmp_path, "e.gltf", ["run", None]))
    assert [(a.index, b and b.index) for a, b in pairs] == [(0, None), (1, 1)]
    # Two clips of one name meet the two of that name in order.
    pairs = match_animations(_clips(tmp_path, "f.gltf", ["x", "x"]), _clips(tmp_path, "g.gltf", ["y", "x", "x"]))
    assert [(a.index, b.index) for a, b in pairs] == [(0, 1), (1, 2)]
    assert [u["animation"] for u in unmatched_animations(_clips(tmp_path, "h.gltf", ["x"]),
                                                         _clips(tmp_path, "i.gltf", ["y", "x"]))] == ["y"]


def _blender_like_stage(path):
    """What Blender's USD export writes for a rigged, moving character: the armature object's own
    Xform samples (translate, orient) and a SkelAnimation of its three joints. The reader sees two
    animations; ``tweenkit convert`` merges them into one glTF animation."""
    import math

    from pxr import Gf, Usd, UsdGeom, UsdSkel, Vt

    stage = Usd.Stage.CreateNew(str(path))
    stage.SetTimeCodesPerSecond(24)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    stage.SetDefaultPrim(UsdGeom.Xform.Define(stage, "/Root").GetPrim())
    arm = UsdGeom.Xform.Define(stage, "/Root/Armature")
    move, turn = arm.AddTranslateOp(), arm.AddOrientOp()
    UsdSkel.Root.Define(stage, "/Root/Armature/Rig")
    skel = UsdSkel.Skeleton.Define(stage, "/Root/Armature/Rig/Skel")
    joints = ["hip", "hip/spine", "hip/spine/head"]
    skel.CreateJointsAttr(joints)
    rest = [Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, 1 if i else 0, 0)) for i in range(3)]
    skel.CreateRestTransformsAttr(rest)
    skel.CreateBindTransformsAttr([Gf.Matrix4d(1).SetTranslate(Gf.Vec3d(0, i, 0)) for i in range(3)])
    anim = UsdSkel.Animation.Define(stage, "/Root/Armature/Rig/Skel/Action")
    anim.CreateJointsAttr(joints)
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPath()])
    rot, tr, sc = anim.CreateRotationsAttr(), anim.CreateTranslationsAttr(), anim.CreateScalesAttr()
    for f in range(1, 25):
        a = 0.05 * f
        rot.Set(Vt.QuatfArray([Gf.Quatf(math.cos(a / 2), 0, 0, math.sin(a / 2))] * 3), f)
        tr.Set(Vt.Vec3fArray([Gf.Vec3f(0, 1 if i else 0, 0) for i in range(3)]), f)
        sc.Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 3), f)
        move.Set(Gf.Vec3d(0.1 * f, 0, 0), f)
        turn.Set(Gf.Quatf(math.cos(a / 4), 0, math.sin(a / 4), 0), f)
    stage.Save()
    return path


def test_a_stage_meets_its_merged_conversion_channel_for_channel(tmp_path, capsys):
    require_module("pxr")
    usd = _blender_like_stage(tmp_path / "rig.usda")
    code, _, err = run_cli(capsys, "convert", usd, tmp_path / "rig.glb")
    assert code == 0, err
    ref, cand = tk.load(usd), tk.load(tmp_path / "rig.glb")
    assert (len(ref.animations), len(cand.animations)) == (2, 1)
    report = tk.measure(ref, cand)
    assert report.unmatched == [] and report.unmatched_animations == []
    assert len(report.channels) == sum(len(a.channels) for a in ref.animations) == len(cand.animations[0].channels)
    assert {c.animation for c in report.channels} == {a.label for a in ref.animations}
    assert report.summary["max_angle_deg"] < 1e-3
    # And the other way round: the one glTF animation meets both of the stage's.
    back = tk.measure(cand, ref)
    assert back.unmatched == [] and back.unmatched_animations == [] and back.summary["max_angle_deg"] < 1e-3
    code, out, err = run_cli(capsys, "compare", usd, tmp_path / "rig.glb")
    assert code == 0, out + err
