"""glTF -> USD -> glTF of every corpus file: the same nodes in the same order with the same names
(a missing name stays missing), the same animations by name with the same channels, keys within
1e-3° and weights within 1e-4; several animations as the variant set ``animation``."""
from __future__ import annotations

import re

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from helpers import CORPUS, corpus_gltf_files  # noqa: E402
from pxr import Usd, UsdGeom, UsdSkel  # noqa: E402

import tweenkit as tk  # noqa: E402
from tweenkit.errors import UsageError  # noqa: E402
from tweenkit.maths import quat as Q  # noqa: E402
from tweenkit.pipelines.convert import convert  # noqa: E402

TOL_DEG = 1e-3
TOL_WEIGHT = 1e-4
#: Files refused, and why (a one-line UsageError naming the file and the JSON pointer).
REFUSED = {
    "Animation_Node_03.gltf": r"/animations/0/channels/0: STEP interpolation",
    "colored_cube_animated.glb": r"/animations/0/channels/0: STEP interpolation",
    "Animation_Skin_06.gltf": r"/skins/1: shares node",
    "Animation_Skin_08.gltf": r"/skins/0: joint node 'transformNode' has a mesh",
    "03_skinned_cylinder.gltf": r"/nodes/6: a skinned mesh node with children",
    "24_animation_pointer.gltf": r"/animations/0/channels/0: channel .*KHR_animation_pointer target other than",
}
#: Files with CUBICSPLINE channels: converted with `fps` (resampled), so the keys are compared
#: with the resampled curve, not the spline.
NEEDS_FPS = 24.0


def dense(track) -> np.ndarray:
    return np.unique(np.concatenate([track.times, np.linspace(track.start, track.end, 97)]))


def round_trip(src, tmp_path):
    """(source scene, back scene, fps) after glTF -> .usda -> .glb."""
    usd, back = tmp_path / "x.usda", tmp_path / "back.glb"
    fps = None
    try:
        convert(src, usd)
    except UsageError as exc:
        if "give `fps`" not in str(exc):
            raise
        fps = NEEDS_FPS
        convert(src, usd, fps=fps)
    convert(usd, back)
    ref = tk.load(src)
    if fps is not None:
        ref, _ = tk.resample(ref, tk.ResampleOptions(fps=fps))
    return ref, tk.load(back), back


def node_rows(raw) -> list[tuple]:
    """Per node: whether it has a name, the name, children, mesh, skin (what the order keeps)."""
    return [("name" in n, n.get("name"), n.get("children"), n.get("mesh"), n.get("skin"))
            for n in raw.get("nodes", [])]


def errors(ref, back) -> tuple[float, float, float]:
    """Max rotation angle (degrees), max weight and max translation / scale difference between
    the two scenes' curves, channels paired by animation (in order), node index and path."""
    deg = weight = other = 0.0
    for a, b in zip([a for a in ref.animations if a.channels], back.animations):
        got = {(c.node, c.path): c.track for c in b.channels}
        for c in a.channels:
            t = dense(c.track)
            u, v = c.track.evaluate(t), got[(c.node, c.path)].evaluate(t)
            if c.path == "rotation":
                deg = max(deg, float(np.degrees(Q.angle(u, v)).max()))
            elif c.path == "weights":
                weight = max(weight, float(np.abs(u - v).max()))
            else:
                other = max(other, float(np.abs(u - v).max()))
    return deg, weight, other


FILES = corpus_gltf_files()


@pytest.fixture(scope="module")
def backs(tmp_path_factory):
    """Every converting corpus file's round trip, once (the validator reads them in one run)."""
    out = {}
    for src in FILES:
        if src.name in REFUSED:
            continue
        try:
            out[src.name] = round_trip(src, tmp_path_factory.mktemp(src.stem))
        except UsageError as exc:  # its own test fails with it
            out[src.name] = exc
    return out


@pytest.mark.parametrize("src", FILES, ids=[p.name for p in FILES])
def test_corpus_round_trip_keeps_nodes_animations_and_keys(backs, src, tmp_path):
    if src.name in REFUSED:
        with pytest.raises(UsageError, match=re.escape(str(src)) + ": " + REFUSED[src.name]) as info:
            convert(src, tmp_path / "x.usda")
        assert "\n" not in str(info.value)
        assert not (tmp_path / "x.usda").exists()
        return
    if isinstance(backs[src.name], Exception):
        raise backs[src.name]
    ref, back, _ = backs[src.name]
    assert node_rows(back.document.raw) == node_rows(ref.document.raw)
    ref_anims = [a for a in ref.animations if a.channels]
    assert [a.name for a in back.animations] == [a.name for a in ref_anims]
    for a, b in zip(ref_anims, back.animations):
        assert sorted((c.node, c.path) for c in b.channels) == sorted((c.node, c.path) for c in a.channels), a.name
    deg, weight, other = errors(ref, back)
    assert deg <= TOL_DEG and weight <= TOL_WEIGHT and other <= 1e-3, (deg, weight, other)


def test_corpus_round_trips_pass_the_khronos_validator(backs, validate):
    done = {name: x[2] for name, x in backs.items() if not isinstance(x, Exception)}
    results = validate([str(back) for back in done.values()])
    assert {name: results[str(back)]["numErrors"] for name, back in done.items()
            if results[str(back)]["numErrors"]} == {}


def test_a_missing_name_stays_missing(backs):
    _, back, path = backs["BoxAnimated.glb"]
    raw = back.document.raw
    assert raw["nodes"] and all("name" not in n for n in raw["nodes"]), path
    assert all("name" not in a for a in raw["animations"])


def test_unnamed_nodes_are_not_given_names_in_usd(tmp_path):
    convert(CORPUS / "gltf" / "BoxAnimated" / "BoxAnimated.glb", tmp_path / "b.usda")
    stage = Usd.Stage.Open(str(tmp_path / "b.usda"))
    xforms = [p for p in stage.Traverse() if p.GetCustomDataByKey("tweenkit:gltfIndex") is not None]
    assert xforms and all(p.GetCustomDataByKey("gltfName") is None for p in xforms)
    assert sorted(p.GetCustomDataByKey("tweenkit:gltfIndex") for p in xforms) == list(range(len(xforms)))


def test_several_animations_are_a_variant_set_pxr_evaluates_as_the_source(tmp_path):
    src = CORPUS / "gltf" / "AssetGenerator_Animation_NodeMisc" / "Animation_NodeMisc_07.gltf"
    convert(src, tmp_path / "m.usda")
    stage = Usd.Stage.Open(str(tmp_path / "m.usda"))
    root = stage.GetDefaultPrim()
    vset = root.GetVariantSets().GetVariantSet("animation")
    assert vset.GetVariantNames() == ["animation_0", "animation_1"]
    assert vset.GetVariantSelection() == "animation_0"
    scene = tk.load(src)
    prim = next(p for p in stage.Traverse() if p.GetCustomDataByKey("tweenkit:gltfIndex") == 0)
    ops = {"rotation": "xformOp:orient", "translation": "xformOp:translate"}
    for variant, anim in zip(["animation_0", "animation_1"], scene.animations):
        vset.SetVariantSelection(variant)
        (ch,) = anim.channels
        attr = prim.GetAttribute(ops[ch.path])
        t = dense(ch.track)
        got = [attr.Get(Usd.TimeCode(x * 24.0)) for x in t]
        if ch.path == "rotation":
            got = np.array([[*q.GetImaginary(), q.GetReal()] for q in got])
            assert np.degrees(Q.angle(ch.track.evaluate(t), got)).max() <= TOL_DEG
        else:
            np.testing.assert_allclose(np.array(got), ch.track.evaluate(t), atol=1e-6)
        # The op the other clip animates holds its rest value in this one.
        other = prim.GetAttribute(ops[({"rotation", "translation"} - {ch.path}).pop()])
        assert other.GetNumTimeSamples() == 0 and other.Get() is not None


def skeleton_rotations(stage, skel_prim, code: float) -> np.ndarray:
    """Joint-local rotations (x, y, z, w) as UsdSkel composes them (bound animation, rest pose for
    the joints it does not hold), in skeleton joint order."""
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(skel_prim))
    xforms = query.ComputeJointLocalTransforms(Usd.TimeCode(code))
    _, rot, _ = UsdSkel.DecomposeTransforms(xforms)
    return np.array([[*q.GetImaginary(), q.GetReal()] for q in rot])


def test_each_clip_variant_binds_its_skel_animation_and_pxr_evaluates_it(tmp_path):
    src = CORPUS / "gltf" / "Robot" / "robot.glb"
    convert(src, tmp_path / "r.usda")
    stage = Usd.Stage.Open(str(tmp_path / "r.usda"))
    vset = stage.GetDefaultPrim().GetVariantSets().GetVariantSet("animation")
    scene = tk.load(src)
    skel = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    joints = [int(i) for i in skel.GetCustomDataByKey("tweenkit:jointIndices")]
    assert len(vset.GetVariantNames()) == len(scene.animations) == 14
    worst = 0.0
    for anim in scene.animations[:3]:
        vset.SetVariantSelection(anim.name)
        (target,) = UsdSkel.BindingAPI(skel).GetAnimationSourceRel().GetTargets()
        assert stage.GetPrimAtPath(target).GetCustomDataByKey("gltfName") == anim.name
        rots = {ch.node: ch.track for ch in anim.channels if ch.path == "rotation"}
        for t in np.linspace(anim.start, anim.end, 7):
            got = skeleton_rotations(stage, skel, t * 24.0)
            for k, node in enumerate(joints):
                want = rots[node].evaluate([t])[0] if node in rots else scene.nodes[node].rotation
                worst = max(worst, float(np.degrees(Q.angle(want, got[k]))))
    assert worst <= TOL_DEG


def test_a_skel_animation_holds_only_the_joints_it_moves(tmp_path):
    src = CORPUS / "gltf" / "AssetGenerator_Animation_Skin" / "Animation_Skin_01.gltf"
    convert(src, tmp_path / "s.usda")
    stage = Usd.Stage.Open(str(tmp_path / "s.usda"))
    (anim,) = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    skel = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    scene = tk.load(src)
    moved = {ch.node for a in scene.animations for ch in a.channels}
    sa = UsdSkel.Animation(anim)
    assert len(sa.GetJointsAttr().Get()) == len(moved) < len(UsdSkel.Skeleton(skel).GetJointsAttr().Get())
    assert sa.GetTranslationsAttr().GetNumTimeSamples() == 0  # only rotations are animated
    assert list(anim.GetCustomDataByKey("tweenkit:animated")) == ["rotation"]
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y


@pytest.mark.parametrize("name", ["AnimatedMorphCube/AnimatedMorphCube.glb",
                                  "BlenderIO_23_multi_prim_vertex_attribute/23_multi_prim_vertex_attribute.gltf"])
def test_morph_targets_become_blend_shapes_pxr_evaluates_as_the_source(tmp_path, name):
    from test_convert import validation_errors

    src = CORPUS / "gltf" / name
    out = tmp_path / "m.usda"
    convert(src, out)
    assert validation_errors(out) == []
    stage = Usd.Stage.Open(str(out))
    scene = tk.load(src)
    raw = scene.document.raw
    (ch,) = [c for a in scene.animations for c in a.channels if c.path == "weights"]
    node = scene.nodes[ch.node]
    holder = next(p for p in stage.Traverse() if p.GetCustomDataByKey("tweenkit:gltfIndex") == ch.node)
    assert holder.IsA(UsdSkel.Root)  # the mesh node carries the minimal skeleton UsdSkel needs
    skel = next(p for p in Usd.PrimRange(holder) if p.IsA(UsdSkel.Skeleton))
    assert list(UsdSkel.Skeleton(skel).GetJointsAttr().Get()) == ["root"]
    meshes = [p for p in Usd.PrimRange(holder) if p.IsA(UsdGeom.Mesh)]
    assert len(meshes) == len(raw["meshes"][node.mesh]["primitives"])
    for mesh, prim in zip(meshes, raw["meshes"][node.mesh]["primitives"]):
        binding = UsdSkel.BindingAPI(mesh)
        shapes = binding.GetBlendShapeTargetsRel().GetTargets()
        assert len(binding.GetBlendShapesAttr().Get()) == len(shapes) == len(prim["targets"])
        for path, target in zip(shapes, prim["targets"]):
            want = scene.document.vertex_attribute({"attributes": target}, "POSITION", "")
            got = np.array(UsdSkel.BlendShape(stage.GetPrimAtPath(path)).GetOffsetsAttr().Get())
            np.testing.assert_allclose(got, want, atol=1e-6)
    query = UsdSkel.Cache().GetSkelQuery(UsdSkel.Skeleton(skel)).GetAnimQuery()
    t = dense(ch.track)
    got = np.array([query.ComputeBlendShapeWeights(Usd.TimeCode(x * 24.0)) for x in t])
    assert np.abs(got - ch.track.evaluate(t)).max() <= TOL_WEIGHT


def test_a_fast_joint_comes_back_at_its_key_times(tmp_path):
    """BrainStem: a key at 591.99934387 / 24 s on a joint turning at 1,444°/s came back 0.00275°
    off (its code was snapped a whole float32 step away); every key time comes back exactly."""
    from gltf_builder import Builder, quats_about_y

    b = Builder()
    b.node(name="joint")
    t = np.array([24.625, 591.99934387 / 24, 24.7083333], dtype=np.float32).astype(np.float64)
    b.animation([(0, "rotation", b.accessor(t, minmax=True), b.accessor(quats_about_y((t - 24.625) * 1444.0)),
                  "LINEAR")], name="spin")
    ref, back, _ = round_trip(b.write(tmp_path / "spin.gltf"), tmp_path)
    a, z = ref.animations[0].channels[0].track, back.animations[0].channels[0].track
    assert np.array_equal(a.times, z.times)
    assert errors(ref, back)[0] < TOL_DEG


def end_bone_rig(tmp_path):
    """A skinned leg as exporters write it: Hips -> Foot.L (the skin's joints) -> Foot.L_end
    (Blender's leaf bone, in no skin), and under Hips an eye bind chain Eye_bind -> Eye_end
    that no vertex follows (Mixamo / eye bind joints); Foot.L and Foot.L_end are animated."""
    from gltf_builder import Builder, quats_about_y

    b = Builder()
    pos = b.accessor(np.array([[0.0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]), minmax=True)
    joints = b.accessor(np.array([[0, 0, 0, 0], [0, 0, 0, 0], [1, 0, 0, 0], [1, 0, 0, 0]]), "u1")
    weights = b.accessor(np.array([[1.0, 0, 0, 0]] * 4))
    idx = b.accessor(np.array([0, 1, 2, 1, 3, 2]), "u2")
    b.doc["bufferViews"][b.doc["accessors"][idx]["bufferView"]]["target"] = 34963
    b.doc["meshes"] = [{"primitives": [{"attributes": {"POSITION": pos, "JOINTS_0": joints, "WEIGHTS_0": weights},
                                        "indices": idx}]}]
    b.node(name="Hips", children=[1, 3])                              # 0
    b.node(name="Foot.L", translation=[0, 1, 0], children=[2])        # 1
    b.node(name="Foot.L_end", translation=[0, 0.5, 0])                # 2
    b.node(name="Eye_bind", translation=[0.2, 1.5, 0], children=[4])  # 3
    b.node(name="Eye_end", translation=[0, 0, 0.1])                   # 4
    b.node(name="Body", mesh=0, skin=0)                               # 5
    ibm = np.stack([np.eye(4), np.linalg.inv(np.array([[1, 0, 0, 0], [0, 1, 0, 1], [0, 0, 1, 0], [0, 0, 0, 1.0]]))])
    b.doc["skins"] = [{"joints": [0, 1], "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(2, 16))}]
    b.doc["scenes"] = [{"nodes": [0, 5]}]
    t = b.accessor(np.array([0.0, 0.5, 1.0]), minmax=True)
    b.animation([(1, "rotation", t, b.accessor(quats_about_y([0, 40, 80])), "LINEAR"),
                 (2, "rotation", t, b.accessor(quats_about_y([0, -30, 10])), "LINEAR")], name="walk")
    return b.write(tmp_path / "rig.gltf")


def test_nodes_under_joints_become_joints_no_vertex_follows(tmp_path, validate):
    """Leaf end bones and bind joints under a skeleton (RobotExpressive's 'Foot.L_end') were
    refused; they are carried as joints of the skeleton, and come back as the same nodes,
    names and order, with their animation."""
    src = end_bone_rig(tmp_path)
    ref, back, path = round_trip(src, tmp_path)
    assert node_rows(back.document.raw) == node_rows(ref.document.raw)
    stage = Usd.Stage.Open(str(tmp_path / "x.usda"))
    skel = next(UsdSkel.Skeleton(p) for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    assert [str(j).rsplit("/", 1)[-1] for j in skel.GetJointsAttr().Get()] == [
        "Hips", "Foot_L", "Foot_L_end", "Eye_bind", "Eye_end"]
    assert sorted((c.node, c.path) for c in back.animations[0].channels) == [(1, "rotation"), (2, "rotation")]
    assert errors(ref, back)[0] <= TOL_DEG
    assert validate([path])[str(path)]["numErrors"] == 0

    def bound_to(scene):  # per vertex, the name of the node it follows (weights are 1, 0, 0, 0)
        doc = scene.document
        prim = doc.raw["meshes"][0]["primitives"][0]
        j = doc.vertex_attribute(prim, "JOINTS_0", "")[:, 0].astype(int)
        return [scene.nodes[doc.raw["skins"][0]["joints"][k]].name for k in j]
    assert bound_to(back) == bound_to(ref) == ["Hips", "Hips", "Foot.L", "Foot.L"]
