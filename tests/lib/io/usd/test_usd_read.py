"""USD reading: time, op stacks, UsdSkel, source curves against pxr's own evaluation, bad files.

Every stage here is authored with pxr directly. The oracle is pxr itself:
``UsdGeom.Xformable.GetLocalTransformation(code)`` (its rotation) for op
stacks and ``attribute.Get(code)`` for SkelAnimation arrays, at times between
the samples as well as at them. Tolerance 1e-3°.

The builders at the top are shared with test_usd_write.py and test_cli_usd.py.
"""
from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from helpers import require_module  # noqa: E402

pxr = require_module("pxr")
from pxr import Gf, Sdf, Usd, UsdGeom, UsdSkel, Vt  # noqa: E402

import tweenkit as tk  # noqa: E402
from tweenkit.errors import InputError  # noqa: E402
from tweenkit.io.usd.curves import EulerOpTrack, OpStackTrack  # noqa: E402
from tweenkit.io.usd.stage import UsdDocument, resolve_tcps  # noqa: E402
from tweenkit.maths import quat as Q  # noqa: E402

ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")
TOL_DEG = 1e-3


# ---------------------------------------------------------------------------------------------
# Builders (pxr only) and the pxr oracle


def new_stage(path: Path, tcps: float | None = 24.0, start=None, end=None) -> Usd.Stage:
    """A stage with the metadata a compliant file has (upAxis, metersPerUnit, defaultPrim /Root)."""
    stage = Usd.Stage.CreateNew(str(path))
    if tcps is not None:
        stage.SetTimeCodesPerSecond(tcps)
    if start is not None:
        stage.SetStartTimeCode(start)
    if end is not None:
        stage.SetEndTimeCode(end)
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Root")
    stage.SetDefaultPrim(root.GetPrim())
    return stage


def gf_quatf(q_xyzw) -> Gf.Quatf:
    x, y, z, w = (float(v) for v in q_xyzw)
    return Gf.Quatf(w, Gf.Vec3f(x, y, z))


def orient_stage(path: Path, tcps: float = 24.0) -> str:
    """orient (quatf) with a sign flip between neighbours and a 170° step."""
    stage = new_stage(path, tcps)
    xf = UsdGeom.Xform.Define(stage, "/Root/Spinner")
    xf.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    op = xf.AddOrientOp()
    rots = Rotation.from_euler("xyz", [[0, 0, 0], [10, 20, 30], [10, 20, 200], [-40, 60, 20]], degrees=True)
    q = rots.as_quat()  # scipy: x, y, z, w
    q[2] *= -1  # same rotation, opposite hemisphere
    for code, qq in zip((0, 10, 20, 34), q):
        op.Set(gf_quatf(qq), code)
    stage.Save()
    return "/Root/Spinner"


EULER_SAMPLES = {0: (0, 0, 0), 12: (120, 80, -200), 24: (400, -95, 30), 36: (10, 170, 720), 40: (10, 170, 725)}


def euler_stage(path: Path, order: str, tcps: float = 24.0, precision: str = "float") -> str:
    """rotate{order} with per-component steps far beyond 180° (values packed X, Y, Z)."""
    stage = new_stage(path, tcps)
    xf = UsdGeom.Xform.Define(stage, "/Root/Arm")
    prec = {"float": UsdGeom.XformOp.PrecisionFloat, "double": UsdGeom.XformOp.PrecisionDouble,
            "half": UsdGeom.XformOp.PrecisionHalf}[precision]
    vec = {"float": Gf.Vec3f, "double": Gf.Vec3d, "half": Gf.Vec3h}[precision]
    xf.AddTranslateOp().Set(Gf.Vec3d(0, 1, 0))
    op = getattr(xf, f"AddRotate{order}Op")(prec)
    for code, v in EULER_SAMPLES.items():
        op.Set(vec(*v), code)
    stage.Save()
    return "/Root/Arm"


def matrix_stage(path: Path) -> str:
    """xformOp:transform samples (rotation about changing axes, translation, uniform scale 2)."""
    stage = new_stage(path)
    xf = UsdGeom.Xform.Define(stage, "/Root/Box")
    op = xf.AddTransformOp()
    for code, (ax, ang, tr) in zip((0, 6, 12, 24), [((1, 0, 0), 0, (0, 0, 0)), ((0, 1, 0), 60, (1, 0, 0)),
                                                   ((1, 1, 0), 150, (1, 2, 0)), ((0, 0, 1), -80, (0, 2, 3))]):
        m = Gf.Matrix4d().SetScale(2.0) * Gf.Matrix4d().SetRotate(Gf.Rotation(Gf.Vec3d(*ax), ang)) \
            * Gf.Matrix4d().SetTranslate(Gf.Vec3d(*tr))
        op.Set(m, code)
    stage.Save()
    return "/Root/Box"


def stack_stage(path: Path) -> str:
    """Several rotation ops, a suffix and an !invert! op: translate, rotateZ:tilt (static),
    rotateY:spin and rotateX (animated), !invert!rotateZ:tilt."""
    stage = new_stage(path)
    xf = UsdGeom.Xform.Define(stage, "/Root/Gimbal")
    xf.AddTranslateOp().Set(Gf.Vec3d(0, 0, 5))
    tilt = xf.AddRotateZOp(opSuffix="tilt")
    tilt.Set(30.0)
    spin = xf.AddRotateYOp(opSuffix="spin")
    for code, v in ((0, 0.0), (24, 400.0), (48, -30.0)):
        spin.Set(v, code)
    rx = xf.AddRotateXOp()
    for code, v in ((0, 0.0), (12, 100.0), (48, 190.0)):
        rx.Set(v, code)
    xf.AddRotateZOp(opSuffix="tilt", isInverseOp=True)
    stage.Save()
    return "/Root/Gimbal"


def spin_stage(path: Path, degrees: float = 360.0, end_code: float = 24, tcps: float = 24.0) -> str:
    """rotateZ 0 -> ``degrees`` in two samples (a full spin for 360)."""
    stage = new_stage(path, tcps)
    xf = UsdGeom.Xform.Define(stage, "/Root/Wheel")
    op = xf.AddRotateZOp(opSuffix="spin")
    op.Set(0.0, 0)
    op.Set(float(degrees), end_code)
    stage.Save()
    return "/Root/Wheel"


SKEL_JOINTS = ["hip", "hip/knee", "hip/knee/ankle"]


def skel_stage(path: Path, tcps: float = 24.0) -> str:
    """SkelRoot / Skeleton (3 joints) / SkelAnimation bound to it, with a skinned mesh."""
    stage = new_stage(path, tcps)
    root = UsdSkel.Root.Define(stage, "/Root/Character")
    skel = UsdSkel.Skeleton.Define(stage, "/Root/Character/Skel")
    skel.CreateJointsAttr(SKEL_JOINTS)
    rest = [Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, 1, 0)), Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, -0.5, 0)),
            Gf.Matrix4d().SetTranslate(Gf.Vec3d(0, -0.5, 0))]
    skel.CreateRestTransformsAttr(rest)
    world = [rest[0], rest[1] * rest[0], rest[2] * rest[1] * rest[0]]
    skel.CreateBindTransformsAttr(world)
    anim = UsdSkel.Animation.Define(stage, "/Root/Character/Skel/Anim")
    anim.CreateJointsAttr(SKEL_JOINTS)
    rot = anim.CreateRotationsAttr()
    tr = anim.CreateTranslationsAttr()
    for code, angles in ((1, [(0, 0, 0)] * 3), (9, [(0, 0, 90), (40, 0, 0), (0, 170, 0)]),
                         (20, [(0, 0, 200), (-40, 10, 0), (0, -170, 0)])):
        q = Rotation.from_euler("xyz", angles, degrees=True).as_quat()
        if code == 20:
            q[1] *= -1  # a hemisphere flip, as real exporters write them
        rot.Set(Vt.QuatfArray([gf_quatf(v) for v in q]), code)
        tr.Set(Vt.Vec3fArray([Gf.Vec3f(0, 1, 0), Gf.Vec3f(0, -0.5, 0), Gf.Vec3f(0, -0.5 - code / 100, 0)]), code)
    anim.CreateScalesAttr().Set(Vt.Vec3hArray([Gf.Vec3h(1, 1, 1)] * 3))
    UsdSkel.BindingAPI.Apply(skel.GetPrim()).CreateAnimationSourceRel().SetTargets([anim.GetPrim().GetPath()])
    mesh = UsdGeom.Mesh.Define(stage, "/Root/Character/Leg")
    mesh.CreatePointsAttr([(0, 1, 0), (0, 0.5, 0), (0, 0, 0.1)])
    mesh.CreateFaceVertexCountsAttr([3])
    mesh.CreateFaceVertexIndicesAttr([0, 1, 2])
    binding = UsdSkel.BindingAPI.Apply(mesh.GetPrim())
    binding.CreateSkeletonRel().SetTargets([skel.GetPrim().GetPath()])
    binding.CreateJointIndicesPrimvar(False, 1).Set([0, 1, 2])
    binding.CreateJointWeightsPrimvar(False, 1).Set([1.0, 1.0, 1.0])
    binding.CreateGeomBindTransformAttr(Gf.Matrix4d(1))
    UsdSkel.BindingAPI.Apply(root.GetPrim())
    stage.Save()
    return "/Root/Character/Skel/Anim"


def local_rotation(stage: Usd.Stage, prim_path: str, codes) -> np.ndarray:
    """pxr's rotation of a prim's local transform at each time code (x, y, z, w), via scipy."""
    xf = UsdGeom.Xformable(stage.GetPrimAtPath(prim_path))
    out = []
    for c in codes:
        m = np.array(xf.GetLocalTransformation(Usd.TimeCode(float(c))), dtype=float).T[:3, :3]
        m = m / np.linalg.norm(m, axis=0)
        u, _, vt = np.linalg.svd(m)
        out.append(Rotation.from_matrix(u @ vt).as_quat())
    return np.array(out)


def skel_rotations(stage: Usd.Stage, anim_path: str, codes) -> np.ndarray:
    """pxr's SkelAnimation rotations ``(T, J, 4)`` x, y, z, w at each time code."""
    attr = UsdSkel.Animation(stage.GetPrimAtPath(anim_path)).GetRotationsAttr()
    return np.array([[(q.GetImaginary()[0], q.GetImaginary()[1], q.GetImaginary()[2], q.GetReal())
                      for q in attr.Get(Usd.TimeCode(float(c)))] for c in codes])


def angle_deg(a, b) -> np.ndarray:
    return np.degrees(Q.angle(Q.normalize(np.asarray(a, float)), Q.normalize(np.asarray(b, float))))


def dense_codes(lo: float, hi: float, n: int = 97) -> np.ndarray:
    return np.unique(np.concatenate([np.linspace(lo - 2, hi + 2, n), [lo, hi]]))


def rotation_channel(scene, prim_path: str):
    return next(c for a in scene.animations for c in a.channels
                if c.path == "rotation" and c.source.get("prim") == prim_path)


# ---------------------------------------------------------------------------------------------
# Source curves against pxr


@pytest.mark.parametrize("case", ["orient", "matrix", "stack", "spin"] + [f"euler-{o}" for o in ORDERS])
def test_source_curve_is_what_pxr_evaluates(tmp_path, case):
    path = tmp_path / "s.usda"
    if case.startswith("euler-"):
        prim = euler_stage(path, case.split("-")[1])
    else:
        prim = {"orient": orient_stage, "matrix": matrix_stage, "stack": stack_stage, "spin": spin_stage}[case](path)
    scene = tk.load(path)
    assert scene.format == "usd" and isinstance(scene.document, UsdDocument)
    ch = rotation_channel(scene, prim)
    codes = dense_codes(0, 48)
    ours = ch.track.evaluate(codes / scene.document.tcps)
    ref = local_rotation(Usd.Stage.Open(str(path)), prim, codes)
    assert angle_deg(ours, ref).max() < TOL_DEG
    # The keys are the composed rotations at the samples.
    keys = local_rotation(Usd.Stage.Open(str(path)), prim, ch.track.times * scene.document.tcps)
    assert angle_deg(ch.track.values, keys).max() < TOL_DEG


def test_skel_animation_channels_are_what_pxr_evaluates(tmp_path):
    path = tmp_path / "skel.usda"
    anim_path = skel_stage(path)
    scene = tk.load(path)
    anim = next(a for a in scene.animations if a.name == anim_path)
    rot = sorted((c for c in anim.channels if c.path == "rotation"), key=lambda c: c.source["joint_index"])
    assert [scene.node_name(c.node) for c in rot] == ["hip", "knee", "ankle"]
    assert {c.path for c in anim.channels} == {"rotation", "translation"}  # scales are static
    codes = dense_codes(1, 20)
    ref = skel_rotations(Usd.Stage.Open(str(path)), anim_path, codes)
    for j, ch in enumerate(rot):
        assert type(ch.track).__name__ == "Track"
        assert ch.track.interpolation == "LINEAR" and ch.track.rotation
        assert angle_deg(ch.track.evaluate(codes / 24.0), ref[:, j]).max() < TOL_DEG
    tr = next(c for c in anim.channels if c.path == "translation" and c.source["joint_index"] == 2)
    assert np.allclose(tr.track.evaluate([20 / 24.0])[0], [0, -0.7, 0], atol=1e-6)


def test_euler_op_track_exposes_authored_order_and_euler_hook(tmp_path):
    path = tmp_path / "e.usda"
    prim = euler_stage(path, "ZXY")
    ch = rotation_channel(tk.load(path), prim)
    assert isinstance(ch.track, EulerOpTrack)
    assert ch.track.authored_order == "ZXY" == ch.track.meta["authored_order"] == ch.source["authored_order"]
    t = np.linspace(0, 2, 9)
    assert np.allclose(ch.track.evaluate_authored_euler(t), ch.track.evaluate(t))
    # A lone single-axis op is authored with its axis first: it never locks.
    path2 = tmp_path / "spin.usda"
    wheel = spin_stage(path2)
    assert rotation_channel(tk.load(path2), wheel).track.authored_order == "ZXY"


def test_orient_channel_is_a_plain_slerped_track(tmp_path):
    path = tmp_path / "o.usda"
    prim = orient_stage(path)
    ch = rotation_channel(tk.load(path), prim)
    assert type(ch.track).__name__ == "Track" and ch.track.interpolation == "LINEAR" and ch.track.rotation
    assert not hasattr(ch.track, "evaluate_authored_euler")


def test_full_spin_in_two_samples_is_a_spin(tmp_path):
    path = tmp_path / "spin.usda"
    prim = spin_stage(path)
    ch = rotation_channel(tk.load(path), prim)
    half = ch.track.evaluate([0.5])[0]  # 180° about Z halfway
    assert angle_deg(half, [0, 0, 1, 0]) < 1e-6
    assert angle_deg(ch.track.values[0], ch.track.values[1]) < 1e-6  # the keys alone say "no motion"


def test_matrix_stack_and_translation_scale_channels(tmp_path):
    path = tmp_path / "m.usda"
    prim = matrix_stage(path)
    scene = tk.load(path)
    chans = {c.path: c for c in scene.animations[0].channels if c.source["prim"] == prim}
    assert set(chans) == {"rotation", "translation", "scale"}
    assert isinstance(chans["rotation"].track, OpStackTrack)
    assert np.allclose(chans["scale"].track.values, 2.0)
    assert np.allclose(chans["translation"].track.values[-1], [0, 2, 3])


@pytest.mark.parametrize("tcps", [24.0, 30.0])
def test_time_codes_become_seconds(tmp_path, tcps):
    path = tmp_path / "t.usda"
    prim = euler_stage(path, "XYZ", tcps=tcps)
    scene = tk.load(path)
    assert scene.document.tcps == tcps
    ch = rotation_channel(scene, prim)
    assert np.allclose(ch.track.times, np.array(sorted(EULER_SAMPLES)) / tcps)


def test_tcps_resolution_order():
    def layer(tcps=None, fps=None):
        lay = Sdf.Layer.CreateAnonymous(".usda")
        if tcps is not None:
            lay.timeCodesPerSecond = tcps
        if fps is not None:
            lay.framesPerSecond = fps
        return lay

    assert resolve_tcps(layer(), None)[0] == 24.0
    assert resolve_tcps(layer(fps=48), None)[0] == 48.0
    assert resolve_tcps(layer(tcps=30, fps=48), None)[0] == 30.0
    assert resolve_tcps(layer(tcps=30), layer(tcps=60))[0] == 60.0  # session tcps first
    assert resolve_tcps(layer(tcps=30), layer(fps=60))[0] == 30.0   # root tcps before session fps
    assert resolve_tcps(layer(fps=50), layer(fps=60))[0] == 60.0    # session fps before root fps
    assert resolve_tcps(layer(tcps=23.976), None)[0] == pytest.approx(23.976)


@pytest.mark.parametrize("value", ["0", "-1"])
def test_non_positive_tcps_is_refused_before_any_time_query(tmp_path, value):
    # usd-core 26.11 hangs querying samples of a root layer with tcps = 0: run in a subprocess.
    path = tmp_path / f"tcps_{value}.usda"
    path.write_text(textwrap.dedent(f"""\
        #usda 1.0
        (
            timeCodesPerSecond = {value}
            defaultPrim = "A"
        )
        def Xform "A"
        {{
            float xformOp:rotateZ.timeSamples = {{ 0: 0, 10: 90 }}
            uniform token[] xformOpOrder = ["xformOp:rotateZ"]
        }}
        """))
    code = ("import sys, tweenkit as tk\n"
            "try:\n    tk.load(sys.argv[1])\nexcept tk.TweenkitError as e:\n    print(e.where, '|', e)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(path)], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert "timeCodesPerSecond is" in proc.stdout and "finite positive" in proc.stdout


def test_a_sublayer_with_tcps_zero_is_refused_too(tmp_path):
    (tmp_path / "sub.usda").write_text('#usda 1.0\n(\n    timeCodesPerSecond = 0\n)\ndef Xform "A"\n{\n'
                                       '    float xformOp:rotateZ.timeSamples = { 0: 0, 10: 90 }\n'
                                       '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n')
    root = tmp_path / "root.usda"
    root.write_text('#usda 1.0\n(\n    timeCodesPerSecond = 24\n    subLayers = [@./sub.usda@]\n)\n')
    code = ("import sys, tweenkit as tk\n"
            "try:\n    tk.load(sys.argv[1])\nexcept tk.TweenkitError as e:\n    print(e)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(root)], capture_output=True, text=True, timeout=60)
    assert "sub.usda declares timeCodesPerSecond = 0" in proc.stdout, proc.stdout + proc.stderr


def test_sublayer_times_are_rescaled_by_composition(tmp_path):
    # The sublayer says 60 tcps; the root 24: USD maps sublayer codes by 24/60, seconds stay.
    sub = tmp_path / "anim.usda"
    prim = euler_stage(sub, "XYZ", tcps=60.0)
    root = new_stage(tmp_path / "root.usda", 24.0)
    root.GetRootLayer().subLayerPaths.append("./anim.usda")
    root.Save()
    a, b = tk.load(sub), tk.load(tmp_path / "root.usda")
    ta, tb = rotation_channel(a, prim).track, rotation_channel(b, prim).track
    assert np.allclose(ta.times, tb.times) and np.allclose(ta.values, tb.values)


def test_nodes_hierarchy_rest_and_document(tmp_path):
    path = tmp_path / "h.usda"
    stage = new_stage(path, start=0, end=48)
    UsdGeom.Xform.Define(stage, "/Root/A").AddTranslateOp().Set(Gf.Vec3d(1, 0, 0))
    stage.DefinePrim("/Root/A/Group")  # typeless: not a node; its children hang on /Root/A
    cube = UsdGeom.Mesh.Define(stage, "/Root/A/Group/Cube")
    cube.CreatePointsAttr([(-1, -1, -1), (1, 1, 1), (2, 0, 0)])
    op = cube.AddRotateYOp()
    op.Set(0.0, 0)
    op.Set(90.0, 48)
    stage.Save()
    scene = tk.load(path)
    names = [n.name for n in scene.nodes]
    assert names == ["Root", "A", "Cube"]
    a, cube_node = scene.nodes[1], scene.nodes[2]
    assert cube_node.parent == a.index and a.parent == 0 and cube_node.index in a.children
    assert np.allclose(a.translation, [1, 0, 0])
    assert scene.document.tcps == 24.0 and scene.document.start_code == 0 and scene.document.end_code == 48
    assert np.allclose(scene.document.mesh_positions(cube_node.mesh)[2], [2, 0, 0])
    info = tk.describe(scene)
    assert info["format"] == "usd"
    assert info["animations"][0]["channels"][0]["where"] == "/Root/A/Group/Cube.xformOp:rotateY"


def test_skeleton_joints_are_nodes_with_rest_and_skin(tmp_path):
    path = tmp_path / "skel.usda"
    skel_stage(path)
    scene = tk.load(path)
    skel = next(n for n in scene.nodes if n.name == "Skel")
    hip, knee, ankle = (next(n for n in scene.nodes if n.name == k) for k in ("hip", "knee", "ankle"))
    assert hip.parent == skel.index and knee.parent == hip.index and ankle.parent == knee.index
    assert np.allclose(knee.translation, [0, -0.5, 0])
    leg = next(n for n in scene.nodes if n.name == "Leg")
    assert leg.skin is not None and scene.skins[leg.skin].joints == [hip.index, knee.index, ankle.index]
    pos, joints, weights = scene.document.skinned_vertices(leg.mesh)
    assert pos.shape == (3, 3) and joints[:, 0].tolist() == [0, 1, 2] and np.allclose(weights[:, 0], 1)


def test_samples_outside_start_end_are_read_with_a_note(tmp_path):
    path = tmp_path / "o.usda"
    stage = new_stage(path, start=0, end=10)
    op = UsdGeom.Xform.Define(stage, "/Root/X").AddRotateXYZOp()
    for c in (-5, 0, 10, 15):
        op.Set(Gf.Vec3f(c * 3, 0, 0), c)
    stage.Save()
    scene = tk.load(path)
    assert scene.animations[0].channels[0].track.times[0] == pytest.approx(-5 / 24)
    assert any("outside startTimeCode" in n for n in scene.notes)


def test_gimbal_analysis_uses_the_authored_order(tmp_path):
    from tweenkit.measurement import gimbal
    path = tmp_path / "g.usda"
    euler_stage(path, "YZX")
    findings = gimbal.find_gimbal(tk.load(path))
    assert findings and findings[0].authored_order == "YZX" and findings[0].order == "YZX"


# ---------------------------------------------------------------------------------------------
# Bad files: InputError with the prim (or attribute) path


BAD = {
    "syntax": ('def Xform "A"\n{\n    float xformOp:rotateZ.timeSamples = {\n        0: 0,\n\n'
               '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ", "line"),
    "nonnumeric-text": ('def Xform "A"\n{\n    float xformOp:rotateZ.timeSamples = { 0: 0, 10: "ninety" }\n'
                        '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ", "parse"),
    "string-op": ('def Xform "A"\n{\n    string xformOp:rotateZ.timeSamples = { 0: "a", 10: "b" }\n'
                  '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ",
                  "expected a number"),
    "nan": ('def Xform "A"\n{\n    float xformOp:rotateZ.timeSamples = { 0: 0, 10: nan }\n'
            '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ", "not finite"),
    "blocked": ('def Xform "A"\n{\n    float xformOp:rotateZ.timeSamples = { 0: 0, 5: None, 10: 90 }\n'
                '    uniform token[] xformOpOrder = ["xformOp:rotateZ"]\n}\n', "/A.xformOp:rotateZ", "blocked"),
    "zero-quat": ('def Xform "A"\n{\n    quatf xformOp:orient.timeSamples = { 0: (1, 0, 0, 0), 10: (0, 0, 0, 0) }\n'
                  '    uniform token[] xformOpOrder = ["xformOp:orient"]\n}\n', "/A.xformOp:orient", "zero-length"),
    "missing-reference": ('def Xform "A" ( references = @./gone.usda@ )\n{\n}\n', "/A", "gone.usda"),
    "skel-short": ('def SkelAnimation "Anim"\n{\n    uniform token[] joints = ["a", "a/b", "a/b/c"]\n'
                   '    quatf[] rotations.timeSamples = { 1: [(1, 0, 0, 0)], 2: [(1, 0, 0, 0)] }\n}\n',
                   "/Anim.rotations", "holds 1 rotations for 3 joints"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_usd_is_an_input_error_naming_the_prim(tmp_path, case):
    body, where, words = BAD[case]
    path = tmp_path / f"{case}.usda"
    path.write_text("#usda 1.0\n" + body)
    with pytest.raises(InputError) as info:
        tk.load(path)
    assert info.value.where == where, str(info.value)
    assert words in str(info.value) and str(path) in str(info.value)


def test_missing_sublayer_is_an_input_error(tmp_path):
    path = tmp_path / "m.usda"
    path.write_text('#usda 1.0\n(\n    subLayers = [@./nothere.usda@]\n)\ndef Xform "A"\n{\n}\n')
    with pytest.raises(InputError, match="nothere.usda"):
        tk.load(path)


# ---------------------------------------------------------------------------------------------
# Geometry and world transforms for the metrics, against pxr


def _scene_skinned_points(scene, node, seconds):
    from tweenkit.model.pose import channel_map, world_matrices

    skin = scene.skins[node.skin]
    anim = next(a for a in scene.animations if any(c.node in skin.joints for c in a.channels))
    world = world_matrices(scene, channel_map(anim), np.array([seconds]), skin.joints)
    pos, slots, weights = scene.document.skinned_vertices(node.mesh)
    out = np.zeros_like(pos)
    for k in range(slots.shape[1]):
        m = np.stack([world[skin.joints[j]][0] @ skin.inverse_bind[j] for j in slots[:, k]])
        out += weights[:, k, None] * (np.einsum("vij,vj->vi", m[:, :3, :3], pos) + m[:, :3, 3])
    return out


@pytest.mark.parametrize("source", ["authored", "usdwg-CesiumMan/CesiumMan.usdz",
                                    "mayausd-skinCluster/skinCluster.usda"])
def test_skinned_vertices_match_usdskel(tmp_path, source):
    """The skinned-vertex metric's geometry is UsdSkel's own skinning (world space)."""
    from helpers import CORPUS

    path = tmp_path / "skel.usda" if source == "authored" else CORPUS / "usd" / source
    if source == "authored":
        skel_stage(path)
    scene = tk.load(path)
    stage = scene.document.stage
    node = next(n for n in scene.nodes if n.skin is not None)
    code = 12.5
    prim = stage.GetPrimAtPath(scene.document.mesh_prims[node.mesh])
    root = prim
    while not root.IsA(UsdSkel.Root):
        root = root.GetParent()
    cache = UsdSkel.Cache()
    cache.Populate(UsdSkel.Root(root), Usd.PrimDefaultPredicate)
    skel = UsdSkel.BindingAPI(prim).GetInheritedSkeleton()
    points = prim.GetAttribute("points").Get(code)
    cache.GetSkinningQuery(prim).ComputeSkinnedPoints(cache.GetSkelQuery(skel).ComputeSkinningTransforms(code),
                                                      points, code)
    to_world = np.array(UsdGeom.Xformable(skel.GetPrim()).ComputeLocalToWorldTransform(code)).T
    ref = np.array(points) @ to_world[:3, :3].T + to_world[:3, 3]
    ours = _scene_skinned_points(scene, node, code / scene.document.tcps)
    assert np.abs(ours - ref).max() < 1e-5 * (1 + np.abs(ref).max())


def test_world_transforms_match_pxr(tmp_path):
    from tweenkit.model.pose import channel_map, world_matrices

    path = tmp_path / "w.usda"
    stage = new_stage(path)
    parent = UsdGeom.Xform.Define(stage, "/Root/Parent")
    parent.AddTranslateOp().Set(Gf.Vec3d(1, 2, 3))
    op = parent.AddRotateXYZOp()
    op.Set(Gf.Vec3f(0, 0, 0), 0)
    op.Set(Gf.Vec3f(90, 45, 400), 24)
    parent.AddScaleOp().Set(Gf.Vec3f(2, 2, 2))
    child = UsdGeom.Xform.Define(stage, "/Root/Parent/Child")
    child.AddTranslateOp().Set(Gf.Vec3d(0, 1, 0))
    orient = child.AddOrientOp()
    orient.Set(Gf.Quatf(1, 0, 0, 0), 0)
    orient.Set(Gf.Quatf(0.7071068, 0.7071068, 0, 0), 24)
    stage.Save()
    scene = tk.load(path)
    node = next(n.index for n in scene.nodes if n.name == "Child")
    reopened = Usd.Stage.Open(str(path))
    for code in (0, 7.5, 24):
        w = world_matrices(scene, channel_map(scene.animations[0]), np.array([code / 24]), [node])[node][0]
        ref = np.array(UsdGeom.Xformable(reopened.GetPrimAtPath("/Root/Parent/Child"))
                       .ComputeLocalToWorldTransform(code)).T
        assert np.allclose(w, ref, atol=1e-5)
