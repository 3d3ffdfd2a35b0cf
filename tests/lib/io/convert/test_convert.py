"""tweenkit.pipelines.convert: glTF -> USD -> glTF keeps every key, pxr evaluates the USD as the
glTF source, both outputs validate (Khronos validator, UsdValidation)."""
from __future__ import annotations

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from helpers import CORPUS, ROOT  # noqa: E402
from pxr import Usd, UsdGeom, UsdSkel, UsdValidation  # noqa: E402

import tweenkit as tk  # noqa: E402
from tweenkit.errors import UsageError  # noqa: E402
from tweenkit.maths import quat as Q  # noqa: E402
from tweenkit.pipelines.convert import convert  # noqa: E402

TOL_DEG = 1e-3
SOURCES = {
    "Robot": CORPUS / "gltf" / "Robot" / "robot.glb",
    "Wizard": CORPUS / "gltf" / "Wizard" / "Wizard.glb",
    "RiggedFigure": CORPUS / "gltf" / "RiggedFigure" / "RiggedFigure.glb",
    "tank": ROOT / "samples" / "tank.gltf",
}
USD_SOURCES = {
    "BoxAnimated": CORPUS / "usd" / "usdwg-BoxAnimated" / "BoxAnimated.usdz",
    "RiggedSimple": CORPUS / "usd" / "usdwg-RiggedSimple" / "RiggedSimple.usdz",
    "CesiumMan": CORPUS / "usd" / "usdwg-CesiumMan" / "CesiumMan.usdz",
    "skinCluster": CORPUS / "usd" / "mayausd-skinCluster" / "skinCluster.usda",
}


def validation_errors(path) -> list[str]:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return [e.GetMessage() for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error]


def sample_times(track) -> np.ndarray:
    """The source key times and a dense grid over them."""
    return np.unique(np.concatenate([track.times, np.linspace(track.start, track.end, 97)]))


def max_deg(a, b) -> float:
    return float(np.degrees(Q.angle(np.asarray(a, float), np.asarray(b, float))).max())


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    """Every source converted to .usda and back to .glb once (several tests read them)."""
    out = {}
    d = tmp_path_factory.mktemp("convert")
    for name, src in SOURCES.items():
        usd, back = d / f"{name}.usda", d / f"{name}_back.glb"
        convert(src, usd)
        convert(usd, back)
        out[name] = (src, usd, back)
    return out


@pytest.fixture(scope="module")
def validator_results(converted, validate):
    return validate([back for _, _, back in converted.values()])


def node_keys(scene) -> list[tuple]:
    """A key per node that survives the round trip even for unnamed or same-named nodes: the
    names along its ancestors, each with its rank among same-named siblings (a skinned mesh
    node, whose place glTF ignores, is keyed by its name and rank among skinned nodes)."""
    keys = [None] * len(scene.nodes)
    skinned = {}

    def walk(children, prefix):
        seen = {}
        for c in children:
            n = scene.nodes[c]
            if n.skin is not None:
                r = skinned[n.name] = skinned.get(n.name, -1) + 1
                keys[c] = ("skinned", n.name, r)
                continue
            k = seen[n.name] = seen.get(n.name, -1) + 1
            keys[c] = prefix + ((n.name, k),)
            walk(n.children, prefix + ((n.name, k),))

    raw = scene.document.raw
    roots = raw["scenes"][raw.get("scene", 0)]["nodes"] if raw.get("scenes") else \
        [n.index for n in scene.nodes if n.parent is None]
    walk(roots, ())
    return keys


@pytest.mark.parametrize("name", list(SOURCES))
def test_round_trip_keeps_every_rotation_key(converted, name):
    src, _, back = converted[name]
    a, b = tk.load(src), tk.load(back)
    assert [x.name for x in a.animations if x.channels] == [x.name for x in b.animations]
    assert sorted(n.name for n in a.nodes) == sorted(n.name for n in b.nodes)  # names mapped back
    ka, kb = node_keys(a), node_keys(b)
    worst, count = 0.0, 0
    for anim_a, anim_b in zip([x for x in a.animations if x.channels], b.animations):
        by_key = {(kb[c.node], c.path): c.track for c in anim_b.channels}
        for ch in anim_a.channels:
            got = by_key[(ka[ch.node], ch.path)]
            t = sample_times(ch.track)
            if ch.path == "rotation":
                worst = max(worst, max_deg(ch.track.evaluate(t), got.evaluate(t)))
                count += 1
            else:
                np.testing.assert_allclose(got.evaluate(t), ch.track.evaluate(t), rtol=0, atol=2e-3)
    assert count and worst <= TOL_DEG, (name, worst)


@pytest.mark.parametrize("name", list(SOURCES))
def test_round_trip_passes_the_khronos_validator(converted, validator_results, name):
    assert validator_results[str(converted[name][2])]["numErrors"] == 0


@pytest.mark.parametrize("name", list(SOURCES))
def test_usd_output_has_no_validation_errors_and_stage_metadata(converted, name):
    _, usd, _ = converted[name]
    assert validation_errors(usd) == []
    stage = Usd.Stage.Open(str(usd))
    assert UsdGeom.GetStageUpAxis(stage) == UsdGeom.Tokens.y
    assert UsdGeom.GetStageMetersPerUnit(stage) == 1.0
    assert stage.GetTimeCodesPerSecond() == 24.0
    assert stage.GetDefaultPrim().GetPath() == "/Root"
    src = tk.load(converted[name][0])
    assert stage.GetStartTimeCode() == pytest.approx(min(a.start for a in src.animations if a.channels) * 24)
    assert stage.GetEndTimeCode() == pytest.approx(max(a.end for a in src.animations if a.channels) * 24)


@pytest.mark.parametrize("name", ["Robot", "Wizard", "RiggedFigure"])
def test_pxr_evaluates_the_skel_animations_as_the_gltf_source(converted, name):
    src, usd, _ = converted[name]
    scene = tk.load(src)
    stage = Usd.Stage.Open(str(usd))
    tcps = stage.GetTimeCodesPerSecond()
    cache = UsdSkel.Cache()
    prims = [p for p in stage.Traverse() if p.IsA(UsdSkel.Animation)]
    anims = [a for a in scene.animations if a.channels]
    assert [p.GetCustomDataByKey("gltfName") or "" for p in prims] == [a.name for a in anims]  # none: unnamed
    worst = 0.0
    for anim, prim in zip(anims, prims):
        query = cache.GetAnimQuery(UsdSkel.Animation(prim))
        skel = stage.GetPrimAtPath(prim.GetCustomDataByKey("tweenkit:skeleton"))
        names = list(skel.GetCustomDataByKey("tweenkit:jointNames"))
        for ch in anim.channels:
            if ch.path != "rotation":
                continue
            j = names.index(scene.nodes[ch.node].name)
            t = sample_times(ch.track)
            got = []
            for tt in t:
                _, rot, _ = query.ComputeJointLocalTransformComponents(Usd.TimeCode(tt * tcps))
                q = rot[j]
                got.append([*q.GetImaginary(), q.GetReal()])
            worst = max(worst, max_deg(ch.track.evaluate(t), got))
    assert worst <= TOL_DEG, worst
    # The first animation is the one bound to the skeleton.
    assert UsdSkel.BindingAPI(skel).GetAnimationSourceRel().GetTargets() == [prims[0].GetPath()]


def test_pxr_evaluates_the_xform_ops_as_the_gltf_source(converted):
    src, usd, _ = converted["tank"]
    scene = tk.load(src)
    stage = Usd.Stage.Open(str(usd))
    by_name = {p.GetCustomDataByKey("gltfName"): p for p in stage.Traverse() if p.IsA(UsdGeom.Xform)}
    for ch in scene.animations[0].channels:
        prim = by_name[scene.nodes[ch.node].name]
        attr = prim.GetAttribute({"rotation": "xformOp:orient", "translation": "xformOp:translate",
                                  "scale": "xformOp:scale"}[ch.path])
        t = sample_times(ch.track)
        got = [attr.Get(Usd.TimeCode(x * 24.0)) for x in t]
        if ch.path == "rotation":
            assert max_deg(ch.track.evaluate(t), [[*q.GetImaginary(), q.GetReal()] for q in got]) <= TOL_DEG
        else:
            np.testing.assert_allclose(np.array(got), ch.track.evaluate(t), atol=1e-5)


def world_matrices(scene, anim, t: float) -> list[np.ndarray]:
    """Node world matrices at time ``t`` (seconds) with ``anim`` applied."""
    from tweenkit.io.usd.curves import trs_matrix

    pose = {(c.node, c.path): c.track.evaluate([t])[0] for c in (anim.channels if anim else [])}
    local = []
    for n in scene.nodes:
        if n.matrix is not None and not any((n.index, p) in pose for p in ("translation", "rotation", "scale")):
            local.append(np.asarray(n.matrix, float))
        else:
            trs = [np.asarray(pose.get((n.index, k), getattr(n, k)), float)[None]
                   for k in ("translation", "rotation", "scale")]
            local.append(trs_matrix(*trs)[0])
    world = [None] * len(scene.nodes)

    def w(i):
        if world[i] is None:
            p = scene.nodes[i].parent
            world[i] = local[i] if p is None else w(p) @ local[i]
        return world[i]

    return [w(i) for i in range(len(scene.nodes))]


def skinned_points(scene, anim, t: float) -> np.ndarray:
    """World-space vertices of every mesh node at ``t``: skinned (glTF's joint matrices) or rigid."""
    world = world_matrices(scene, anim, t)
    keys = node_keys(scene)
    out = []
    for n in sorted(scene.nodes, key=lambda n: repr(keys[n.index])):
        if n.mesh is None:
            continue
        if n.skin is None:
            p = scene.document.mesh_positions(n.mesh)
            out.append(p @ world[n.index][:3, :3].T + world[n.index][:3, 3])
            continue
        skin = scene.skins[n.skin]
        pos, slots, weights = scene.document.skinned_vertices(n.mesh)
        mats = np.stack([world[j] @ skin.inverse_bind[k] for k, j in enumerate(skin.joints)])
        ph = np.concatenate([pos, np.ones((len(pos), 1))], axis=1)
        per = np.einsum("vkab,vb->vka", mats[slots], ph)[..., :3]
        out.append((per * weights[..., None]).sum(1))
    return np.concatenate(out)


@pytest.mark.parametrize("name", list(SOURCES))
def test_round_trip_skins_the_same_vertices(converted, name):
    src, _, back = converted[name]
    a, b = tk.load(src), tk.load(back)
    anim_a = next(x for x in a.animations if x.channels)
    anim_b = b.animations[0]
    for t in (anim_a.start, 0.5 * (anim_a.start + anim_a.end), anim_a.end):
        pa, pb = skinned_points(a, anim_a, t), skinned_points(b, anim_b, t)
        scale = 1.0 + float(np.abs(pa).max())
        np.testing.assert_allclose(pb, pa, rtol=0, atol=1e-4 * scale)


def test_names_are_sanitized_and_mapped_back(converted):
    _, usd, back = converted["Robot"]
    stage = Usd.Stage.Open(str(usd))
    skel = next(p for p in stage.Traverse() if p.IsA(UsdSkel.Skeleton))
    tokens = [str(j) for j in UsdSkel.Skeleton(skel).GetJointsAttr().Get()]
    assert all(".L" not in tok and ".R" not in tok for tok in tokens)
    assert "Foot.L" in list(skel.GetCustomDataByKey("tweenkit:jointNames"))
    assert "Foot.L" in {n.name for n in tk.load(back).nodes}


def test_rigid_meshes_become_usd_meshes_and_come_back(converted):
    _, usd, back = converted["Wizard"]
    stage = Usd.Stage.Open(str(usd))
    meshes = [p for p in stage.Traverse() if p.IsA(UsdGeom.Mesh)]
    m = UsdGeom.Mesh(meshes[0])
    assert m.GetPointsAttr().Get() and m.GetFaceVertexIndicesAttr().Get() and m.GetNormalsAttr().Get()
    assert UsdGeom.PrimvarsAPI(meshes[0]).GetPrimvar("st").Get() is not None
    # The staff hangs off a joint: in USD a rigid skin (one joint, weight 1) ...
    staff = next(p for p in meshes if p.GetParent().GetCustomDataByKey("gltfName") == "Wizard_Staff")
    q = UsdSkel.BindingAPI(staff)
    assert q.GetJointIndicesPrimvar().GetInterpolation() == UsdGeom.Tokens.constant
    # ... and back in glTF a child of that joint again.
    b = tk.load(back)
    node = next(n for n in b.nodes if n.name == "Wizard_Staff")
    assert b.nodes[node.parent].name == "Weapon.R"
    raw = b.document.raw
    prim = raw["meshes"][node.mesh]["primitives"][0]
    assert {"POSITION", "NORMAL", "TEXCOORD_0"} <= set(prim["attributes"]) and "indices" in prim
    assert "min" in raw["accessors"][prim["attributes"]["POSITION"]]


def test_fps_resamples_and_sets_the_rate(tmp_path):
    out = tmp_path / "tank30.usda"
    convert(SOURCES["tank"], out, fps=30)
    stage = Usd.Stage.Open(str(out))
    assert stage.GetTimeCodesPerSecond() == 30.0
    turret = next(p for p in stage.Traverse() if p.GetCustomDataByKey("gltfName") == "turret")
    codes = turret.GetAttribute("xformOp:orient").GetTimeSamples()
    assert codes == pytest.approx([float(k) for k in range(61)], abs=1e-9)


def test_cubicspline_needs_fps(tmp_path):
    src = CORPUS / "gltf" / "BlenderIO_01_cs_rotate" / "01_cs_rotate.gltf"
    with pytest.raises(UsageError, match="give `fps`"):
        convert(src, tmp_path / "cs.usda")
    assert not (tmp_path / "cs.usda").exists()
    convert(src, tmp_path / "cs.usda", fps=24)
    assert validation_errors(tmp_path / "cs.usda") == []


@pytest.mark.parametrize("src, message", [
    (CORPUS / "gltf" / "AssetGenerator_Animation_Node" / "Animation_Node_03.gltf", "STEP interpolation"),
    (CORPUS / "gltf" / "AssetGenerator_Animation_Skin" / "Animation_Skin_06.gltf", "shares node"),
])
def test_refused_inputs_say_why_and_write_nothing(tmp_path, src, message):
    with pytest.raises(UsageError, match=message):
        convert(src, tmp_path / "out.usda")
    assert list(tmp_path.iterdir()) == []


def test_same_format_and_usdz_output_are_refused(tmp_path):
    with pytest.raises(UsageError, match="between glTF and USD"):
        convert(SOURCES["tank"], tmp_path / "t.glb")
    with pytest.raises(UsageError, match="usdz"):
        convert(SOURCES["tank"], tmp_path / "t.usdz")


@pytest.mark.parametrize("name", list(USD_SOURCES))
def test_usd_corpus_to_gltf_validates(tmp_path, validate, name):
    out = tmp_path / f"{name}.glb"
    convert(USD_SOURCES[name], out)
    assert validate([out])[str(out)]["numErrors"] == 0
    scene = tk.load(out)
    src = tk.load(USD_SOURCES[name])
    # Every SkelAnimation / xform rotation key of the source is a key of the output.
    worst = 0.0
    got = {(scene.nodes[c.node].name, c.path): c.track for a in scene.animations for c in a.channels}
    for a in src.animations:
        for c in a.channels:
            if c.path == "rotation":
                tr = got[(src.nodes[c.node].name, "rotation")]
                t = sample_times(c.track)
                worst = max(worst, max_deg(c.track.evaluate(t), tr.evaluate(t)))
    assert worst <= TOL_DEG


def test_usd_euler_ops_need_fps(tmp_path, validate):
    src = CORPUS / "usd" / "openusd-timeSampling" / "timeSampling.usda"
    with pytest.raises(UsageError, match="`fps`"):
        convert(src, tmp_path / "a.glb")
    out = tmp_path / "a.glb"
    convert(src, out, fps=24)
    assert validate([out])[str(out)]["numErrors"] == 0


def test_awkward_names_become_valid_unique_prims_and_come_back(tmp_path):
    import json
    import shutil

    doc = json.loads(SOURCES["tank"].read_text())
    for n in doc["nodes"]:
        if n["name"].startswith("wheel"):
            n["name"] = "wheel"  # four siblings of one name
    doc["nodes"][6]["name"] = "1 turret/ä"
    src = tmp_path / "awkward.gltf"
    src.write_text(json.dumps(doc))
    shutil.copy(SOURCES["tank"].with_suffix(".bin"), tmp_path / "tank.bin")
    usd, back = tmp_path / "awkward.usda", tmp_path / "back.glb"
    convert(src, usd)
    convert(usd, back)
    stage = Usd.Stage.Open(str(usd))
    from pxr import Sdf

    names = [p.GetName() for p in stage.Traverse() if p.IsA(UsdGeom.Xform)]
    assert all(Sdf.Path.IsValidIdentifier(n) for n in names)
    assert {"wheel", "wheel_1", "wheel_2", "wheel_3"} <= set(names)
    assert sorted(n.name for n in tk.load(back).nodes) == sorted(n["name"] for n in doc["nodes"])


def test_a_chain_deeper_than_the_call_stack_converts_both_ways(tmp_path):
    """1,500 nodes deep (Python's stack holds ~1,000 frames): with the limit raised the chain
    becomes 1,500 nested prims and comes back a glTF chain; at the default limit its prim
    paths (depth², 1.1 M names from 30 KB) are refused as out of proportion, nothing written."""
    import sys

    from tweenkit import budget
    from tweenkit.errors import InputError

    sys.path.insert(0, str(ROOT / "tests"))
    from hostile.hierarchy_cases import write_chain

    n = 1500
    src = write_chain(tmp_path, n, [0, n - 1])
    out = tmp_path / "chain.usda"
    with pytest.raises(InputError, match="out of proportion to the file"):
        convert(src, out)
    assert not out.exists()
    with budget.limit(100 * budget.MAX_SAMPLES):
        convert(src, out)
        back = tmp_path / "back.gltf"
        convert(out, back)
    stage = Usd.Stage.Open(str(out))
    deepest = max(len(p.GetPath().pathString.split("/")) for p in stage.Traverse())
    assert deepest >= n + 1   # /Root/n0/.../n1499
    scene = tk.load(back)
    assert len(scene.nodes) == n and sorted(x.parent for x in scene.nodes if x.parent is not None) == list(range(n - 1))


STATIC_EULER = """#usda 1.0
(
    defaultPrim = "Root"
    timeCodesPerSecond = 24
    upAxis = "Y"
    metersPerUnit = 1
)
def Xform "Root"
{
    double3 xformOp:translate.timeSamples = { 0: (0, 1, 0), 24: (0, 2, 0) }
    float3 xformOp:rotateXYZ.timeSamples = { 0: (-90, 0, 30), 12: (-90, 0, 30), 24: (-90, 0, 30) }
    uniform token[] xformOpOrder = ["xformOp:translate", "xformOp:rotateXYZ"]
    def Xform "Arm"
    {
        float3 xformOp:rotateXYZ = (0, 45, 0)
        quatf xformOp:orient.timeSamples = { 0: (1, 0, 0, 0), 24: (0.7071068, 0, 0.7071068, 0) }
        uniform token[] xformOpOrder = ["xformOp:rotateXYZ", "xformOp:orient"]
    }
}
"""


def test_static_euler_ops_are_not_an_animation(tmp_path, validate):
    """Blender 4.2's UsdSkel export: rotateXYZ ops that hold one value (as time samples, or as
    a default beside an animated orient) are the rest pose, not an animation: no `fps` needed."""
    src = tmp_path / "static.usda"
    src.write_text(STATIC_EULER)
    out = tmp_path / "static.glb"
    convert(src, out)
    assert validate([out])[str(out)]["numErrors"] == 0
    back, stage = tk.load(out), Usd.Stage.Open(str(src))
    got = {(back.nodes[c.node].name, c.path): c.track for c in back.animations[0].channels}
    assert sorted(got) == [("Arm", "rotation"), ("Root", "rotation"), ("Root", "translation")]
    held = got[("Root", "rotation")].values   # the samples of one value: a held rotation
    assert np.allclose(held, held[:1])
    for code in (0.0, 12.0, 24.0):  # pxr's world transform of each prim, against the glTF's
        t = code / 24
        for name in ("Root", "Arm"):
            prim = stage.GetPrimAtPath("/Root" if name == "Root" else "/Root/Arm")
            want = np.array(UsdGeom.Xformable(prim).ComputeLocalToWorldTransform(code)).T
            node = next(n.index for n in back.nodes if n.name == name)
            got = world_matrices(back, back.animations[0], t)[node]
            assert np.allclose(got, want, atol=1e-5), (name, code)
