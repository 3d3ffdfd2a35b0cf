"""Animation data rules: each rule fires on the condition it names and stays quiet otherwise.

Files are built by hand (tests/gltf_builder.py), then their JSON is edited to
break one thing. Document rules run on the raw document, so they are tested
on files the strict reader refuses too.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from helpers import require_module

from tweenkit import load
from tweenkit.errors import UsageError
from tweenkit.io.gltf.document import load_document
from tweenkit.rules import (
    ALL_RULES,
    CODES,
    LEVELS,
    RULES,
    RULES_BY_CODE,
    SEVERITIES,
    UNIT_TOLERANCE,
    Finding,
    Rule,
    RuleConfig,
    check_document,
    check_scene,
    describe_rules,
    make_config,
    match_codes,
    parse_severity,
    scene_findings,
    sort_findings,
    split_codes,
)

VALIDATOR_CODES = {
    "ACCESSOR_ANIMATION_INPUT_NEGATIVE", "ACCESSOR_ANIMATION_INPUT_NON_INCREASING",
    "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION", "ANIMATION_DUPLICATE_TARGETS",
    "ANIMATION_CHANNEL_TARGET_NODE_MATRIX", "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS",
    "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE", "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT",
    "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS", "ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS",
    "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT", "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT",
    "UNRESOLVED_REFERENCE",
}


# ---------------------------------------------------------------------------------------------
# builders


def rotation_file(tmp_path: Path, name="f.gltf", times=(0.0, 0.5, 1.0), quats=None, interp="LINEAR",
                  edit=None, tangents=None, out_tangents=None) -> Path:
    """One node, one rotation channel; ``edit(doc)`` changes the JSON after writing."""
    b = Builder()
    b.node(name="arm")
    q = quats_about_y(np.linspace(0, 90, len(times))) if quats is None else np.asarray(quats, dtype=np.float64)
    t = b.accessor(np.asarray(times, dtype=np.float64), minmax=True)
    if interp == "CUBICSPLINE":
        tan = np.zeros_like(q) if tangents is None else tangents
        outs = tan if out_tangents is None else out_tangents
        out = np.stack([tan, q, outs], axis=1).reshape(-1, 4)
    else:
        out = q
    o = b.accessor(out)
    b.animation([(0, "rotation", t, o, interp)], name="wave")
    path = b.write(tmp_path / name, "datauri")
    if edit is not None:
        doc = json.loads(path.read_text())
        edit(doc)
        path.write_text(json.dumps(doc))
    return path


def doc_codes(path, **kw) -> list[str]:
    findings, unreadable = check_document(load_document(path), **kw)
    assert unreadable is None, unreadable
    return [f.code for f in findings]


def doc_findings(path, **kw) -> list[Finding]:
    findings, unreadable = check_document(load_document(path), **kw)
    assert unreadable is None, unreadable
    return findings


def scene_codes(path, fps=30.0) -> list[str]:
    return [f.code for f in scene_findings(load(path), fps=fps)]


# ---------------------------------------------------------------------------------------------
# the registry


def test_every_rule_is_listed_with_code_severity_and_description():
    assert len(CODES) == len(set(CODES)) == len(RULES)
    for r in RULES:
        assert isinstance(r, Rule) and r.code and r.description and r.severity in SEVERITIES
        assert r.scope in ("document", "scene", "threshold", "check")
        assert r.code.isupper() and " " not in r.code
    # every validator code the issue names, with its exact string
    assert VALIDATOR_CODES <= set(CODES)
    assert all(RULES_BY_CODE[c].validator for c in VALIDATOR_CODES)
    # the four rules that existed keep their codes
    for c in ("ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION",
              "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS", "ACCESSOR_ANIMATION_INPUT_NEGATIVE",
              "TWEENKIT_ROTATION_HEMISPHERE_FLIP"):
        assert c in CODES
    assert RULES_BY_CODE["TWEENKIT_ROTATION_HEMISPHERE_FLIP"].severity == "warning"
    beyond = [c for c in CODES if c.startswith("TWEENKIT_")]
    assert {"TWEENKIT_ROTATION_THROUGH_ZERO", "TWEENKIT_DUPLICATE_KEYS", "TWEENKIT_CONSTANT_TRACK",
            "TWEENKIT_KEYS_DENSER_THAN_FPS", "TWEENKIT_LONG_KEY_GAP", "TWEENKIT_CHANNEL_STARTS_AFTER_ANIMATION",
            "TWEENKIT_CHANNEL_ENDS_BEFORE_ANIMATION", "TWEENKIT_USD_EULER_JUMP",
            "TWEENKIT_USD_TCPS_NOT_AUTHORED"} <= set(beyond)
    rows = describe_rules()
    assert [r["code"] for r in rows] == list(CODES)
    assert all(r["effective"] == r["severity"] for r in rows)


def test_finding_to_dict_is_stable():
    f = Finding("X", "error", "m", "/a", "anim", "node", 1.5, 3, "/animations/0/channels/0")
    assert f.to_dict() == {"code": "X", "severity": "error", "message": "m", "pointer": "/a", "animation": "anim",
                           "node": "node", "time": 1.5, "key": 3, "channel": "/animations/0/channels/0"}


def test_a_valid_file_has_no_document_findings(tmp_path):
    assert doc_codes(rotation_file(tmp_path)) == []
    assert check_scene(load(rotation_file(tmp_path, "g.gltf")), fps=30) == []


# ---------------------------------------------------------------------------------------------
# document rules (the validator's codes), including on files the reader refuses


def test_negative_and_non_increasing_times(tmp_path):
    p = rotation_file(tmp_path, times=(-1.0, 0.0, 1.0, 0.5), quats=quats_about_y([0, 10, 20, 30]))
    with pytest.raises(Exception):
        load(p)  # the strict reader refuses it
    found = doc_findings(p)
    codes = [f.code for f in found]
    assert codes == ["ACCESSOR_ANIMATION_INPUT_NEGATIVE", "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"]
    neg, inc = found
    assert neg.pointer == "/animations/0/samplers/0/input" and neg.key == 0 and neg.time == -1.0
    assert inc.key == 3 and inc.time == 0.5 and inc.animation == "wave" and inc.node == "arm"
    # the message names the file, the pointer, the animation, the channel, the key and its time
    assert str(p) in inc.message and inc.pointer in inc.message and "wave" in inc.message
    assert "arm rotation (channel 0)" in inc.message and "key 3 at 0.5 s" in inc.message


@pytest.mark.parametrize("interp", ["LINEAR", "STEP", "CUBICSPLINE"])
def test_non_unit_quaternions(tmp_path, interp):
    q = quats_about_y([0, 45, 90])
    q[1] *= 1.5
    p = rotation_file(tmp_path, quats=q, interp=interp)
    found = [f for f in doc_findings(p) if f.code == "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"]
    assert len(found) == 1
    f = found[0]
    assert f.key == 1 and f.time == 0.5 and f.pointer == "/animations/0/channels/0/sampler"
    assert "length 1.5" in f.message


def test_non_unit_tolerance_is_the_validators(tmp_path):
    q = quats_about_y([0, 45, 90])
    q[1] *= 1 + UNIT_TOLERANCE * 0.9
    assert doc_codes(rotation_file(tmp_path, "a.gltf", quats=q)) == []
    q[1] *= (1 + UNIT_TOLERANCE * 1.5) / (1 + UNIT_TOLERANCE * 0.9)
    assert doc_codes(rotation_file(tmp_path, "b.gltf", quats=q)) == [
        "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"]


def test_cubicspline_tangents_are_not_checked_for_unit_length(tmp_path):
    q = quats_about_y([0, 45, 90])
    p = rotation_file(tmp_path, quats=q, interp="CUBICSPLINE", tangents=np.full_like(q, 3.0))
    assert "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION" not in doc_codes(p)


def test_zero_length_key_is_named(tmp_path):
    q = quats_about_y([0, 45, 90])
    q[2] = 0
    f = doc_findings(rotation_file(tmp_path, quats=q))[0]
    assert f.code == "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION" and "zero-length" in f.message


def test_nan_values(tmp_path):
    q = quats_about_y([0, 45, 90])
    q[1, 0] = np.nan
    f = doc_findings(rotation_file(tmp_path, quats=q))
    assert [x.code for x in f] == ["ACCESSOR_INVALID_FLOAT"]
    assert f[0].pointer == "/animations/0/samplers/0/output" and f[0].key == 1
    p = rotation_file(tmp_path, "t.gltf", times=(0.0, np.inf, 2.0))
    assert "ACCESSOR_INVALID_FLOAT" in doc_codes(p)


def test_count_mismatch_including_cubicspline(tmp_path):
    def drop_one(doc):
        doc["accessors"][1]["count"] -= 1
    p = rotation_file(tmp_path, edit=drop_one)
    f = doc_findings(p)
    assert [x.code for x in f] == ["ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT"]
    assert f[0].pointer == "/animations/0/channels/0/sampler" and "need 3" in f[0].message
    # CUBICSPLINE: 3 elements per key
    def as_cubic(doc):
        doc["animations"][0]["samplers"][0]["interpolation"] = "CUBICSPLINE"
    p = rotation_file(tmp_path, "c.gltf", edit=as_cubic)
    f = [x for x in doc_findings(p) if x.code == "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT"]
    assert len(f) == 1 and "× 3" in f[0].message and "need 9" in f[0].message


def test_cubicspline_with_one_key(tmp_path):
    p = rotation_file(tmp_path, times=(0.0,), quats=quats_about_y([10]), interp="CUBICSPLINE")
    f = doc_findings(p)
    assert [x.code for x in f] == ["ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS"]
    assert f[0].pointer == "/animations/0/samplers/0/input"


def test_input_without_bounds_and_invalid_formats(tmp_path):
    def edit(doc):
        del doc["accessors"][0]["min"]
    assert doc_codes(rotation_file(tmp_path, "a.gltf", edit=edit)) == ["ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"]

    def vec2_times(doc):
        doc["accessors"][0]["type"] = "VEC2"
        doc["accessors"][0]["count"] = 1
    assert "ANIMATION_SAMPLER_INPUT_ACCESSOR_INVALID_FORMAT" in doc_codes(rotation_file(tmp_path, "b.gltf", edit=vec2_times))

    def scalar_rotation(doc):
        doc["accessors"][1]["type"] = "VEC3"
    f = doc_findings(rotation_file(tmp_path, "c.gltf", edit=scalar_rotation))
    assert "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT" in [x.code for x in f]

    def normalized_float(doc):
        doc["accessors"][1]["normalized"] = True
    codes = doc_codes(rotation_file(tmp_path, "d.gltf", edit=normalized_float))
    assert "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT" in codes  # explained: no "unreadable" error


def test_byte_stride_on_animation_accessors(tmp_path):
    b = Builder()
    b.node(name="arm")
    t = b.accessor(np.array([0.0, 1.0]), minmax=True)
    o = b.accessor(quats_about_y([0, 90]), stride=20)
    b.animation([(0, "rotation", t, o, "LINEAR")])
    p = b.write(tmp_path / "s.gltf", "datauri")
    f = doc_findings(p)
    assert [x.code for x in f] == ["ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"]
    assert f[0].pointer == "/animations/0/samplers/0/output"


def test_targets_duplicate_matrix_weights_skin(tmp_path):
    def duplicate(doc):
        a = doc["animations"][0]
        a["channels"].append(dict(a["channels"][0]))
    f = doc_findings(rotation_file(tmp_path, "a.gltf", edit=duplicate))
    assert [x.code for x in f] == ["ANIMATION_DUPLICATE_TARGETS"]
    assert f[0].pointer == "/animations/0/channels/0/target" and "channel 1" in f[0].message

    def matrix(doc):
        doc["nodes"][0]["matrix"] = [1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1]
    assert doc_codes(rotation_file(tmp_path, "b.gltf", edit=matrix)) == ["ANIMATION_CHANNEL_TARGET_NODE_MATRIX"]

    def weights(doc):
        doc["animations"][0]["channels"][0]["target"]["path"] = "weights"
        doc["accessors"][1].update(type="SCALAR", count=3)
    codes = doc_codes(rotation_file(tmp_path, "c.gltf", edit=weights))
    assert "ANIMATION_CHANNEL_TARGET_NODE_WEIGHTS_NO_MORPHS" in codes

    def skinned(doc):
        doc["nodes"][0].update(skin=0, mesh=0)
        doc["meshes"] = [{"primitives": [{"attributes": {}}]}]
        doc["skins"] = [{"joints": [0]}]
    f = doc_findings(rotation_file(tmp_path, "d.gltf", edit=skinned))
    assert [(x.code, x.severity) for x in f] == [("ANIMATION_CHANNEL_TARGET_NODE_SKIN", "warning")]


def test_unresolved_references(tmp_path):
    def edit(doc):
        doc["animations"][0]["samplers"][0]["output"] = 9
        doc["animations"][0]["channels"].append({"sampler": 4, "target": {"node": 0, "path": "scale"}})
        doc["animations"][0]["channels"].append({"sampler": 0, "target": {"node": 7, "path": "translation"}})
    f = doc_findings(rotation_file(tmp_path, edit=edit))
    assert sorted((x.code, x.pointer) for x in f) == [
        ("UNRESOLVED_REFERENCE", "/animations/0/channels/1/sampler"),
        ("UNRESOLVED_REFERENCE", "/animations/0/channels/2/target/node"),
        ("UNRESOLVED_REFERENCE", "/animations/0/samplers/0/output"),
    ]


def test_pointer_channels_resolve_their_node(tmp_path):
    def edit(doc):
        doc["animations"][0]["channels"][0]["target"] = {
            "path": "pointer", "extensions": {"KHR_animation_pointer": {"pointer": "/nodes/3/rotation"}}}
    f = doc_findings(rotation_file(tmp_path, edit=edit))
    assert [(x.code, x.pointer) for x in f] == [
        ("UNRESOLVED_REFERENCE", "/animations/0/channels/0/target/extensions/KHR_animation_pointer/pointer")]


def test_accessors_without_data(tmp_path):
    def no_views(doc):
        for a in doc["accessors"]:
            a.pop("bufferView")
    codes = doc_codes(rotation_file(tmp_path, edit=no_views))
    assert codes == ["TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA", "TWEENKIT_SAMPLER_ACCESSOR_WITHOUT_DATA"]


def test_unknown_interpolation_and_empty_accessors(tmp_path):
    def quadratic(doc):
        doc["animations"][0]["samplers"][0]["interpolation"] = "QUADRATIC"
    assert doc_codes(rotation_file(tmp_path, "a.gltf", edit=quadratic)) == ["TWEENKIT_SAMPLER_INTERPOLATION_UNKNOWN"]

    def empty(doc):
        doc["accessors"][0]["count"] = 0
    f = doc_findings(rotation_file(tmp_path, "b.gltf", edit=empty))
    assert [x.code for x in f] == ["TWEENKIT_SAMPLER_ACCESSOR_EMPTY"]


def test_unreadable_accessor_data_is_reported_not_raised(tmp_path):
    def past_end(doc):
        doc["accessors"][1]["byteOffset"] = 4096
    findings, unreadable = check_document(load_document(rotation_file(tmp_path, edit=past_end)))
    assert unreadable is not None and "/accessors/1" in str(unreadable)


@pytest.mark.parametrize("value", [None, "x", [], {}, [1], 1.5, -1, True, 10 ** 12])
@pytest.mark.parametrize("where", ["samplers.input", "samplers.output", "samplers.interpolation", "channels.sampler",
                                   "channels.target", "channels.target.node", "channels.target.path", "accessor.type",
                                   "accessor.componentType", "accessor.count", "accessor.bufferView", "animation",
                                   "animations", "nodes", "accessors", "node"])
def test_document_rules_survive_any_type_anywhere(tmp_path, value, where):
    def edit(doc):
        a = doc["animations"][0]
        if where.startswith("samplers."):
            a["samplers"][0][where.split(".")[1]] = value
        elif where == "channels.sampler":
            a["channels"][0]["sampler"] = value
        elif where == "channels.target":
            a["channels"][0]["target"] = value
        elif where.startswith("channels.target."):
            a["channels"][0]["target"][where.split(".")[2]] = value
        elif where.startswith("accessor."):
            doc["accessors"][1][where.split(".")[1]] = value
        elif where == "animation":
            doc["animations"][0] = value
        elif where == "node":
            doc["nodes"][0] = value
        else:
            doc[where] = value
    p = rotation_file(tmp_path, edit=edit)
    findings, unreadable = check_document(load_document(p))
    assert all(isinstance(f, Finding) and f.severity in SEVERITIES for f in findings)


# ---------------------------------------------------------------------------------------------
# scene rules (beyond the validator)


def test_hemisphere_flip(tmp_path):
    q = quats_about_y([0, 30, 60, 90])
    q[2] *= -1
    times = (0.0, 1.0, 2.0, 3.0)
    f = scene_findings(load(rotation_file(tmp_path, times=times, quats=q)), fps=30)
    flips = [x for x in f if x.code == "TWEENKIT_ROTATION_HEMISPHERE_FLIP"]
    assert len(flips) == 1 and flips[0].key == 2 and flips[0].severity == "warning"
    assert "2 such pair(s)" in flips[0].message and flips[0].pointer == "/animations/0/samplers/0/output"
    # STEP holds: the sign changes nothing
    assert "TWEENKIT_ROTATION_HEMISPHERE_FLIP" not in scene_codes(
        rotation_file(tmp_path, "s.gltf", times=times, quats=q, interp="STEP"))


def test_through_zero(tmp_path):
    q = quats_about_y([0, 30, 30])
    q[2] = -q[1]  # the same rotation, antipodal: a componentwise lerp passes through 0
    codes = scene_codes(rotation_file(tmp_path, quats=q))
    assert "TWEENKIT_ROTATION_THROUGH_ZERO" in codes
    # CUBICSPLINE: tangents that pull the curve through the origin
    # p(1/2) = v0/2 + b0/8 + v1/2 - a1/8 = 0 for b0 = -4 v0, a1 = 4 v1 (t_d = 1)
    q = quats_about_y([0, 10])
    ins, outs = np.zeros_like(q), np.zeros_like(q)
    outs[0], ins[1] = -4 * q[0], 4 * q[1]
    p = rotation_file(tmp_path, "c.gltf", times=(0.0, 1.0), quats=q, interp="CUBICSPLINE", tangents=ins,
                      out_tangents=outs)
    assert "TWEENKIT_ROTATION_THROUGH_ZERO" in scene_codes(p)
    assert "TWEENKIT_ROTATION_THROUGH_ZERO" not in scene_codes(rotation_file(tmp_path, "ok.gltf"))


def test_duplicate_keys_and_constant_tracks(tmp_path):
    q = quats_about_y([0, 30, 30, 30, 60])
    f = [x for x in scene_findings(load(rotation_file(tmp_path, times=(0, 1, 2, 3, 4), quats=q)))
         if x.code == "TWEENKIT_DUPLICATE_KEYS"]
    assert len(f) == 1 and f[0].key == 2 and f[0].severity == "info" and "1 keys could be saved" in f[0].message
    q = quats_about_y([20, 20, 20, 20])
    q[2] *= -1  # the same rotation with the other sign is still a duplicate
    f = scene_findings(load(rotation_file(tmp_path, "c.gltf", times=(0, 1, 2, 3), quats=q)))
    const = [x for x in f if x.code == "TWEENKIT_CONSTANT_TRACK"]
    assert len(const) == 1 and "3 keys could be saved" in const[0].message
    assert "TWEENKIT_DUPLICATE_KEYS" not in [x.code for x in f]


def test_keys_denser_than_the_target_fps(tmp_path):
    times = np.arange(0, 61) / 60.0
    p = rotation_file(tmp_path, times=times, quats=quats_about_y(np.linspace(0, 90, 61)))
    f = [x for x in scene_findings(load(p), fps=30) if x.code == "TWEENKIT_KEYS_DENSER_THAN_FPS"]
    assert len(f) == 1 and "~60 fps" in f[0].message and "30 fps target" in f[0].message
    assert "TWEENKIT_KEYS_DENSER_THAN_FPS" not in scene_codes(p, fps=60)
    assert "TWEENKIT_KEYS_DENSER_THAN_FPS" not in [x.code for x in scene_findings(load(p), fps=None)]


def test_long_gap(tmp_path):
    times = [0, 0.1, 0.2, 0.3, 0.4, 5.0]
    p = rotation_file(tmp_path, times=times, quats=quats_about_y(np.linspace(0, 90, 6)))
    f = [x for x in scene_findings(load(p)) if x.code == "TWEENKIT_LONG_KEY_GAP"]
    assert len(f) == 1 and f[0].key == 4 and f[0].time == pytest.approx(0.4)


def test_channel_starts_after_or_ends_before_its_animation(tmp_path):
    b = Builder()
    b.node(name="a")
    b.node(name="b")
    t1 = b.accessor(np.array([0.0, 2.0]), minmax=True)
    t2 = b.accessor(np.array([0.5, 1.5]), minmax=True)
    o = b.accessor(quats_about_y([0, 90]))
    b.animation([(0, "rotation", t1, o, "LINEAR"), (1, "rotation", t2, o, "LINEAR")], name="clip")
    p = b.write(tmp_path / "r.gltf", "datauri")
    f = {x.code: x for x in scene_findings(load(p))}
    late, early = f["TWEENKIT_CHANNEL_STARTS_AFTER_ANIMATION"], f["TWEENKIT_CHANNEL_ENDS_BEFORE_ANIMATION"]
    assert late.node == "b" and late.time == 0.5 and late.severity == "info"
    assert early.node == "b" and early.key == 1 and early.time == 1.5


# USD rules on the contract the USD reader provides (tweenkit.io.usd.curves.RotationOp in track.ops,
# channel.source["prim"], document.tcps / tcps_source), on a hand-made scene.


def _usd_scene(tmp_path, op_values_deg, tcps_source="root layer timeCodesPerSecond"):
    from types import SimpleNamespace

    from tweenkit.model.curves import Track
    from tweenkit.model.scene import Animation, Channel, Node, Scene

    times = np.arange(len(op_values_deg)) / 24.0
    op = SimpleNamespace(name="xformOp:rotateZ", op_type="rotateZ", times=times, animated=True,
                         values=np.radians(np.asarray(op_values_deg, dtype=float)).reshape(-1, 1))
    track = Track(times, quats_about_y(op_values_deg), "LINEAR", True)
    track.ops = [op]
    ch = Channel(node=0, path="rotation", track=track, where="/World/arm.xformOp:rotateZ",
                 source={"kind": "xform", "prim": "/World/arm"})
    doc = SimpleNamespace(tcps=24.0, tcps_source=tcps_source)
    return Scene(path=tmp_path / "x.usda", format="usd", nodes=[Node(0, "arm")],
                 animations=[Animation("xformOps", 0, [ch])], document=doc)


def test_usd_euler_jump(tmp_path):
    f = [x for x in scene_findings(_usd_scene(tmp_path, [0, 10, 350, 355])) if x.code == "TWEENKIT_USD_EULER_JUMP"]
    assert len(f) == 1 and f[0].pointer == "/World/arm.xformOp:rotateZ" and f[0].key == 2
    assert "340°" in f[0].message
    assert "TWEENKIT_USD_EULER_JUMP" not in [x.code for x in scene_findings(_usd_scene(tmp_path, [0, 90, 179]))]


def test_usd_time_codes_per_second_not_authored(tmp_path):
    f = [x for x in scene_findings(_usd_scene(tmp_path, [0, 10], "fallback (24)"))
         if x.code == "TWEENKIT_USD_TCPS_NOT_AUTHORED"]
    assert len(f) == 1 and f[0].pointer == "/" and "24 time codes per second" in f[0].message
    assert "TWEENKIT_USD_TCPS_NOT_AUTHORED" not in [x.code for x in scene_findings(_usd_scene(tmp_path, [0, 10]))]


def test_usd_rules_on_a_real_stage(tmp_path):
    require_module("pxr")
    p = tmp_path / "spin.usda"
    p.write_text('#usda 1.0\n(\n    startTimeCode = 0\n    endTimeCode = 10\n)\n'
                 'def Xform "A" {\n'
                 '    float3 xformOp:rotateXYZ.timeSamples = { 0: (0, 0, 10), 5: (0, 0, 350), 10: (0, 0, 355) }\n'
                 '    uniform token[] xformOpOrder = ["xformOp:rotateXYZ"]\n}\n')
    codes = [f.code for f in scene_findings(load(p))]
    assert "TWEENKIT_USD_EULER_JUMP" in codes and "TWEENKIT_USD_TCPS_NOT_AUTHORED" in codes


# ---------------------------------------------------------------------------------------------
# configuration


def test_config_ignore_only_severity(tmp_path):
    q = quats_about_y([0, 45, 90])
    q[1] *= 1.5
    def edit(doc):
        del doc["accessors"][0]["max"]
    p = rotation_file(tmp_path, quats=q, edit=edit)
    both = ["ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS", "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"]
    assert doc_codes(p) == both
    assert doc_codes(p, config=make_config(ignore="ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS")) == both[1:]
    assert doc_codes(p, config=make_config(ignore="animation_*")) == both[1:]  # patterns, any case
    assert doc_codes(p, config=make_config(only=["ACCESSOR_*"])) == both[1:]
    f = doc_findings(p, config=make_config(severity="ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION=warning"))
    assert [(x.code, x.severity) for x in f] == [(both[0], "error"), (both[1], "warning")]
    assert doc_codes(p, config=make_config(severity=[f"{both[0]}=off"])) == both[1:]
    # later entries win, patterns too
    c = make_config(severity="*=info,ANIMATION_*=off")
    assert c.level(both[0]) is None and c.level(both[1]) == "info"
    assert c.enabled() and all(c.level(r.code) != "error" for r in c.enabled())


def test_config_rejects_unknown_codes_and_levels():
    with pytest.raises(UsageError, match="unknown rule code 'NOPE'"):
        make_config(ignore="NOPE")
    with pytest.raises(UsageError, match="`only`"):
        make_config(only="X_*")
    with pytest.raises(UsageError, match="error, warning, info, off"):
        make_config(severity="TWEENKIT_LONG_KEY_GAP=loud")
    with pytest.raises(UsageError, match="CODE=LEVEL"):
        parse_severity("TWEENKIT_LONG_KEY_GAP")
    assert split_codes(" a, b ,,") == ("A", "B") and split_codes(["a,b", "c"]) == ("A", "B", "C")
    assert match_codes("TWEENKIT_USD_*") == ["TWEENKIT_USD_EULER_JUMP", "TWEENKIT_USD_TCPS_NOT_AUTHORED"]
    assert LEVELS == ("error", "warning", "info", "off")


def test_sort_findings_puts_errors_first():
    fs = [Finding("A", "info", ""), Finding("B", "error", ""), Finding("C", "warning", ""), Finding("D", "error", "")]
    assert [f.code for f in sort_findings(fs)] == ["B", "D", "C", "A"]
    assert RuleConfig() == ALL_RULES


# ---------------------------------------------------------------------------------------------
# the shared per-file columns equal the per-track / per-accessor definitions


def _random_tracks(rng, n=60):
    """Tracks of mixed interpolation, dtype, width and length, with repeats, sign flips and
    near-antipodal keys; some share a times array."""
    from tweenkit.model.curves import Track

    out, times = [], None
    for _ in range(n):
        k = int(rng.choice([1, 2, 3, 5, 9]))
        interp = str(rng.choice(["LINEAR", "LINEAR", "STEP", "CUBICSPLINE"]))
        rot = bool(rng.random() < 0.5)
        t = times if times is not None and len(times) == k and rng.random() < 0.5 else \
            np.cumsum(rng.choice([1 / 30, 1 / 24, 0.5], size=k))
        times = t
        v = rng.normal(size=(k, 4 if rot else int(rng.choice([1, 3]))))
        v = v[np.sort(rng.integers(0, max(1, k // 2), k))] if rng.random() < 0.5 else v  # repeats
        if rot:
            v /= np.linalg.norm(v, axis=1, keepdims=True)
            v *= np.where(rng.random((k, 1)) < 0.3, -1.0, 1.0)  # hemisphere flips
            if k > 1 and rng.random() < 0.2:
                v[-1] = -v[-2] * (1 + 1e-5)  # antipodal neighbours
        v = v.astype(np.float32) if rng.random() < 0.6 else v
        tan = dict(in_tangents=np.zeros(v.shape), out_tangents=rng.normal(size=v.shape) * (rng.random() < 0.5)) \
            if interp == "CUBICSPLINE" else {}
        out.append(Track(t, v, interp, rot, **tan))
    return out


@pytest.mark.parametrize("seed", range(5))
def test_track_columns_equal_the_per_track_definitions(seed):
    from tweenkit.rules.data import TrackColumns, same_as_previous_reference

    tracks = _random_tracks(np.random.default_rng(seed))
    cols = TrackColumns(tracks)
    for i, tr in enumerate(tracks):
        same = same_as_previous_reference(tr)
        assert np.array_equal(cols.same(i), same)
        assert cols.constant[i] == (tr.keys >= 2 and bool(np.all(same)))
        assert cols.any_same[i] == bool(np.any(same))
        dt = np.diff(tr.times)
        if len(dt):
            assert cols.median_dt[i] == float(np.median(dt)) and cols.max_dt[i] == float(np.max(dt))
        if cols.screened[i]:
            # a track the screens clear has no negative dot and no LINEAR interval through zero
            d = np.einsum("ij,ij->i", tr.values[1:], tr.values[:-1])
            assert cols.hemisphere_suspect[i] or not np.any(d < 0)
            assert cols.through_zero_suspect[i] or not np.any(np.sqrt(np.clip((1 + d) / 2, 0, None)) < 1e-2)


def _random_layout_file(tmp_path, rng, i):
    """A glTF whose animation accessors vary in layout (strides, offsets, sparse, no bufferView,
    normalized integers) and hold some bad data (NaN, negative or stalled times, non-unit keys)."""
    b = Builder()
    b.node(name="n")
    chans = []
    for c in range(6):
        k = int(rng.choice([1, 2, 5, 40]))
        t = np.cumsum(rng.random(k)) - rng.choice([0.0, 0.5])
        if k > 1 and rng.random() < 0.3:
            t[-1] = t[0]
        layout = [dict(), dict(stride=8), dict(byte_offset=2), dict(byte_offset=4), dict(no_view=True)]
        ti = b.accessor(t, minmax=True, **layout[int(rng.integers(len(layout)))] if rng.random() < 0.4 else {})
        q = rng.normal(size=(k, 4))
        q /= np.linalg.norm(q, axis=1, keepdims=True)
        q[rng.random(k) < 0.2] *= rng.choice([1.007, 1.0078, 0.5])
        dt = str(rng.choice(["f4", "f4", "i2"]))
        if dt == "f4" and rng.random() < 0.2:
            q[0, 0] = np.nan
        sparse = ([0], [[0, 0, 0, 1]]) if rng.random() < 0.15 else None
        oi = b.accessor(q, dtype=dt, normalized=dt != "f4", sparse=sparse,
                        **(dict(stride=20) if rng.random() < 0.15 else {}))
        chans.append((0, "rotation", ti, oi, "LINEAR"))
    b.animation(chans)
    return b.write(tmp_path / f"layout{i}.gltf")


@pytest.mark.parametrize("seed", range(4))
def test_document_screens_clear_only_what_the_exact_tests_clear(tmp_path, seed):
    from tweenkit.rules.document_model import DocumentContext
    from tweenkit.rules.document_rules import (
        _finite_screen,
        _input_screen,
        _unit_screen,
    )

    rng = np.random.default_rng(seed)
    for i in range(8):
        doc = load_document(_random_layout_file(tmp_path, rng, i))
        ctx = DocumentContext(doc)
        a = ctx.acc
        finite, unit, inputs = _finite_screen(ctx), _unit_screen(ctx), _input_screen(ctx)
        for j in range(a.n):
            if not a.fast[j]:
                assert not finite[j] and not unit[j] and not inputs["clear"][j]
                continue
            data = doc.accessor(j, float32=True)  # a fast accessor decodes, to exactly its stored floats
            assert np.array_equal(data.reshape(-1), a.floats([j])[0], equal_nan=True)
            assert finite[j] == bool(np.all(np.isfinite(data)))
            if unit[j]:
                assert np.all(np.abs(np.linalg.norm(data, axis=1) - 1) <= UNIT_TOLERANCE)
            if inputs["clear"][j]:
                t = data[:, 0]
                assert inputs["negative"][j] == bool(np.any(t < 0))
                assert inputs["stalls"][j] == bool(np.any(t[1:] <= t[:-1]))
        # groups of chunks() cover the accessors in order, each once
        idx = np.flatnonzero(a.fast)
        groups = list(a.chunks(idx, limit=64))
        assert np.array_equal(np.concatenate([g for g, _, _ in groups]) if groups else idx, idx)


def test_json_columns_read_values_like_the_per_item_helpers():
    from tweenkit.rules.data import HUGE, index_column, int_column, segment_any

    values = [0, 3, -1, True, False, None, 2.0, "1", [1], 10 ** 30, -10 ** 30, 2 ** 62]
    # rules.framework.as_index: a non-negative int that is not a bool; too large for int64 stays "an index"
    assert index_column(values).tolist() == [0, 3, -1, -1, -1, -1, -1, -1, -1, HUGE, -1, HUGE]
    assert int_column(values).tolist() == [0, 3, -1, -1, -1, -1, -1, -1, -1, -1, -1, -1]
    assert index_column([1, 2]).tolist() == [1, 2] and index_column([]).tolist() == []
    mask = np.array([False, True, False, False, True])
    assert segment_any(mask, np.array([0, 1, 2, 2, 4, 5])).tolist() == [False, True, False, False, True]


@pytest.mark.parametrize("scale, times", [(1.0, (0.0, 0.5, 1.0)), (1.0 + UNIT_TOLERANCE * 0.99, (0.0, 0.5, 1.0)),
                                          (1.01, (-0.5, 0.5, 1.0)), (0.98, (-1.0, 0.0, 2.0))])
def test_screens_fed_by_the_reader_find_the_same(tmp_path, scale, times):
    """The unit and input screens take the reader's measurements (unit_error, checked_times)
    when the document was read: the findings equal those of a bare document."""
    path = rotation_file(tmp_path, times=times, quats=quats_about_y(np.linspace(0, 90, 3)) * scale)
    doc = load(path).document
    assert doc.unit_error and doc.checked_times
    read, _ = check_document(doc, ALL_RULES)
    bare, _ = check_document(load_document(path), ALL_RULES)
    assert [f.message for f in read] == [f.message for f in bare]
