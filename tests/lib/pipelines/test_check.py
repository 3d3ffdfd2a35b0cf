"""check verdicts: spec errors are findings ("failed"), unreadable files are "error";
the rule configuration; the corpus/invalid files against the validator's own reports;
and the --force repairs.
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from gltf_builder import quats_about_y
from helpers import CORPUS, rotation_file

from tweenkit import load, save
from tweenkit.errors import InputError, UsageError
from tweenkit.operations.resample import ResampleOptions
from tweenkit.operations.repair import REPAIRABLE, repair_notes, repair_scene
from tweenkit.pipelines.inputs import load_checked
from tweenkit.pipelines.check import (
    CHECK_DEFAULTS,
    CheckOptions,
    check_file,
    check_files,
    options_from,
)
from tweenkit.pipelines.config import load_defaults

INVALID = CORPUS / "invalid"
#: A check given a target rate: it resamples and measures (a bare check only applies the rules).
MEASURED = CheckOptions(ResampleOptions(fps=30, method="slerp"))


def animation_code(code: str, pointer: str) -> bool:
    """The codes the verdict comparison covers: the validator's animation codes."""
    return code.startswith(("ACCESSOR_ANIMATION_", "ANIMATION_")) or \
        (code == "UNRESOLVED_REFERENCE" and pointer.startswith("/animations"))


def non_unit(tmp_path, name="n.gltf"):
    q = quats_about_y([0, 45, 90])
    q[1] *= 1.2
    return rotation_file(tmp_path, name, quats=q)


# ---------------------------------------------------------------------------------------------
# verdicts


def test_valid_file_passes(tmp_path):
    r = check_file(rotation_file(tmp_path), MEASURED)
    assert r.status == "passed" and r.findings == [] and r.channels


def test_without_a_rate_only_the_rules_run(tmp_path):
    # A bare check (no rate) judges the data; it measures no resample nobody asked for.
    r = check_file(rotation_file(tmp_path))
    assert r.status == "passed" and r.channels == [] and r.summary == {}
    assert CHECK_DEFAULTS.resample is None and CHECK_DEFAULTS.validated().max_angle_deg is None
    assert MEASURED.validated().max_angle_deg == 1.0  # a rate without a limit: the 1° default


def test_spec_errors_fail_with_findings_even_when_the_reader_refuses(tmp_path):
    p = rotation_file(tmp_path, times=(0.0, 1.0, 0.5))
    with pytest.raises(InputError):
        load(p)
    r = check_file(p)
    assert r.status == "failed" and r.error is None and r.channels == []
    assert [f.code for f in r.findings] == ["ACCESSOR_ANIMATION_INPUT_NON_INCREASING", "TWEENKIT_NOT_MEASURED"]
    assert r.findings[1].severity == "info" and "not resampled or measured" in r.findings[1].message
    assert r.animations == ["wave"]
    assert r.status == "failed"


def test_spec_errors_on_a_readable_file_still_measure(tmp_path):
    r = check_file(non_unit(tmp_path), MEASURED)
    assert r.status == "failed" and r.channels and r.summary
    assert r.findings[0].code == "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"


@pytest.mark.parametrize("edit, where", [
    (lambda d: d["buffers"][0].update(uri="missing.bin"), "/buffers/0/uri"),
    (lambda d: d["bufferViews"][1].update(byteLength=4096), "/bufferViews/1"),
    (lambda d: d["buffers"][0].update(byteLength=4096), "/buffers/0/byteLength"),
])
def test_unreadable_data_is_an_error(tmp_path, edit, where):
    r = check_file(rotation_file(tmp_path, edit=edit))
    assert r.status == "error" and where in r.error


def test_not_json_and_truncated_glb_are_errors(tmp_path):
    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    glb = rotation_file(tmp_path, "x.glb")
    glb.write_bytes(glb.read_bytes()[:40])
    results = check_files([bad, glb, rotation_file(tmp_path)])
    assert [r.status for r in results] == ["error", "passed", "error"]
    assert "invalid JSON" in results[0].error and "GLB" in results[2].error
    assert any(r.status == "error" for r in results)



@pytest.mark.parametrize("enabled", [True, False])
def test_the_collector_is_paused_per_file_and_restored(tmp_path, enabled):
    """check_file pauses the cyclic collector and leaves it as it found it, also after a
    file that cannot be read."""
    import gc

    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    was = gc.isenabled()
    try:
        gc.enable() if enabled else gc.disable()
        for path in (rotation_file(tmp_path), bad):
            check_file(path)
            assert gc.isenabled() == enabled
    finally:
        gc.enable() if was else gc.disable()

def test_findings_come_errors_first(tmp_path):
    q = quats_about_y([0, 30, 60, 90])
    q[2] *= -1  # a hemisphere flip (warning)
    q[3] *= 1.5  # and a non-unit key (error)
    r = check_file(rotation_file(tmp_path, quats=q, times=(0, 1, 2, 3)))
    sev = [f.severity for f in r.findings]
    assert sev == sorted(sev, key=["error", "warning", "info"].index)
    assert "TWEENKIT_ROTATION_HEMISPHERE_FLIP" in [f.code for f in r.findings]


# ---------------------------------------------------------------------------------------------
# configuration


def test_severity_override_changes_the_verdict(tmp_path):
    p = non_unit(tmp_path)
    code = "ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"
    assert check_file(p).status == "failed"
    relaxed = CheckOptions(severity=((code, "warning"),))
    r = check_file(p, relaxed)
    assert r.status == "passed" and r.findings[0].severity == "warning"
    assert check_file(p, CheckOptions(severity=((code, "warning"),), strict=True)).status == "failed"
    assert check_file(p, CheckOptions(ignore=(code,))).status == "passed"
    assert check_file(p, CheckOptions(only=("TWEENKIT_*",))).status == "passed"
    with pytest.raises(UsageError):
        check_file(p, CheckOptions(ignore=("NOPE",)))


def test_threshold_findings_are_configurable_too(tmp_path):
    p = rotation_file(tmp_path, quats=quats_about_y([0, 170, 0]), times=(0.0, 0.04, 1.0))
    base = CheckOptions(ResampleOptions(fps=5, method="slerp"), max_angle_deg=0.01)
    assert "TWEENKIT_MAX_ANGLE_EXCEEDED" in [f.code for f in check_file(p, base).findings]
    r = check_file(p, CheckOptions(ResampleOptions(fps=5, method="slerp"), max_angle_deg=0.01, severity=(("TWEENKIT_MAX_ANGLE_EXCEEDED", "warning"),),
                                   ignore=("TWEENKIT_KEYS_DENSER_THAN_FPS",)))
    assert r.status == "passed"


def test_ignoring_a_blocking_error_leaves_an_unreadable_file(tmp_path):
    p = rotation_file(tmp_path, times=(0.0, 1.0, 0.5))
    r = check_file(p, CheckOptions(ignore=("ACCESSOR_ANIMATION_INPUT_NON_INCREASING",)))
    assert r.status == "error" and "increase strictly" in r.error


def test_options_from_config_and_command_line():
    conf = {"fps": 24.0, "ignore": ["TWEENKIT_LONG_KEY_GAP"], "severity": {"TWEENKIT_CONSTANT_TRACK": "warning"}}
    o = options_from(conf, {"fps": None, "strict": True})
    assert o.resample.fps == 24.0 and o.strict and o.ignore == ("TWEENKIT_LONG_KEY_GAP",) and o.only is None
    assert o.rules().level("TWEENKIT_CONSTANT_TRACK") == "warning"
    o = options_from(conf, {"ignore": "TWEENKIT_DUPLICATE_KEYS", "severity": ["TWEENKIT_CONSTANT_TRACK=off"],
                            "only": "TWEENKIT_*,ACCESSOR_*"})
    assert o.ignore == ("TWEENKIT_DUPLICATE_KEYS",)  # the command line replaces the list
    assert o.rules().level("TWEENKIT_CONSTANT_TRACK") is None  # and wins per code
    assert o.rules().level("TWEENKIT_LONG_KEY_GAP") == "warning"
    assert o.rules().level("ANIMATION_DUPLICATE_TARGETS") is None  # not in --only
    assert options_from({}, {}) == CHECK_DEFAULTS
    with pytest.raises(UsageError, match="`severity`"):
        options_from({}, {"severity": "TWEENKIT_CONSTANT_TRACK=sometimes"})


def test_pyproject_rule_settings(tmp_path):
    (tmp_path / "pyproject.toml").write_text(
        '[tool.tweenkit]\nignore = ["TWEENKIT_CHANNEL_*"]\nonly = "TWEENKIT_*, ACCESSOR_*"\n'
        'severity = { TWEENKIT_ROTATION_HEMISPHERE_FLIP = "error" }\n')
    conf = load_defaults(tmp_path)
    assert conf == {"ignore": ("TWEENKIT_CHANNEL_*",), "only": ("TWEENKIT_*", "ACCESSOR_*"),
                    "severity": (("TWEENKIT_ROTATION_HEMISPHERE_FLIP", "error"),)}
    assert options_from(conf, {}).rules().level("TWEENKIT_ROTATION_HEMISPHERE_FLIP") == "error"
    for bad, where in (('ignore = ["NOPE"]', "[tool.tweenkit] ignore: unknown rule code 'NOPE'"),
                       ('severity = { TWEENKIT_LONG_KEY_GAP = "loud" }',
                        "[tool.tweenkit.severity] TWEENKIT_LONG_KEY_GAP: must be one of error, warning, info, off, "
                        "got 'loud'"),
                       ('severity = { TWEENKIT_LONG_KEY_GAP = 3 }', "[tool.tweenkit.severity] TWEENKIT_LONG_KEY_GAP: "),
                       ("only = [1]", "[tool.tweenkit] only: must be a list of rule codes, got [1]")):
        (tmp_path / "pyproject.toml").write_text(f"[tool.tweenkit]\n{bad}\n")
        with pytest.raises(InputError) as info:
            load_defaults(tmp_path)
        assert str(tmp_path / "pyproject.toml") in str(info.value) and where in str(info.value)


# ---------------------------------------------------------------------------------------------
# corpus/invalid: the validator's expected reports


def _reports():
    return sorted(INVALID.rglob("*.gltf.report.json"))


@pytest.mark.parametrize("report", _reports(), ids=lambda p: str(p.relative_to(INVALID)))
def test_invalid_corpus_matches_the_validator(report):
    """Same animation codes as the validator's expected report; an animation error there means
    the file does not pass here. (Deliberate differences: see the README's rules section.)"""
    data = json.loads(report.read_text())
    messages = data["issues"]["messages"]
    expected = {m["code"] for m in messages if animation_code(m["code"], m.get("pointer", ""))}
    r = check_file(Path(str(report)[: -len(".report.json")]))
    ours = {f.code for f in r.findings if animation_code(f.code, f.pointer)}
    assert ours == expected, (r.status, r.error, [f.message for f in r.findings])
    if any(m["severity"] == 0 and animation_code(m["code"], m.get("pointer", "")) for m in messages):
        assert r.status in ("failed", "error")


def test_invalid_corpus_is_all_there():
    assert len(_reports()) >= 50


MAGNUM = sorted(p for p in INVALID.glob("magnum-*/*") if p.suffix in (".gltf", ".glb")) + \
    sorted(INVALID.glob("real-world-*/*.glb"))


def test_magnum_cases_match_the_live_validator(validate):
    """No report files ship with them: compare with the validator run here."""
    live = validate(MAGNUM)
    differences = {}
    for path in MAGNUM:
        expected = {m["code"] for m in live[str(path)]["messages"] if animation_code(m["code"], m["pointer"])}
        r = check_file(path)
        ours = {f.code for f in r.findings if animation_code(f.code, f.pointer)}
        if ours != expected:
            differences[path.name] = (sorted(expected - ours), sorted(ours - expected))
    assert differences == {}


@pytest.mark.parametrize("name, codes", [
    ("magnum-GltfImporter-animation/animation-patching.gltf",  # shortest-path and normalization patching
     {"ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION", "TWEENKIT_ROTATION_HEMISPHERE_FLIP"}),
    ("magnum-GltfImporter-animation/animation-splines-single-or-no-keyframes.gltf",
     {"ANIMATION_SAMPLER_INPUT_ACCESSOR_TOO_FEW_ELEMENTS", "TWEENKIT_SAMPLER_ACCESSOR_EMPTY"}),
    ("magnum-GltfImporter-animation/animation-invalid.gltf",  # an unknown interpolation, among others
     {"TWEENKIT_SAMPLER_INTERPOLATION_UNKNOWN", "UNRESOLVED_REFERENCE",
      "ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_FORMAT"}),
    ("magnum-TinyGltfImporter-animation/animation-invalid-track-size-mismatch.gltf",
     {"ANIMATION_SAMPLER_OUTPUT_ACCESSOR_INVALID_COUNT", "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"}),
])
def test_magnum_cases_give_clear_findings(name, codes):
    r = check_file(INVALID / name)
    assert codes <= {f.code for f in r.findings}
    assert r.status in ("failed", "error")
    for f in r.findings:
        assert f.message.startswith(str(INVALID / name)) and f.code in f.code.upper()


# ---------------------------------------------------------------------------------------------
# every command repairs what has one repair, refuses the rest; --force also unflips


def test_spec_errors_with_one_repair_are_repaired_by_default(tmp_path):
    p = non_unit(tmp_path)
    scene, repairs = load_checked(p)
    assert [r.code for r in repairs] == ["ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION"]
    assert "normalized 1 non-unit key(s)" in str(repairs[0]) and str(repairs[0]).startswith(f"{p}: /animations/0/")
    assert repairs[0].count == 1
    assert repair_notes(repairs) == ["repaired 1 non-unit rotation keys in 1 channel(s) (divided by their length)"]
    q = scene.animations[0].channels[0].track.values
    assert np.allclose(np.linalg.norm(q, axis=1), 1)
    assert load_checked(p, force=True)[1][0].code == repairs[0].code  # force changes nothing here


def test_repair_notes_are_one_line_per_kind_with_counts():
    from tweenkit.operations.repair import Repair

    stride = "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"
    # 624 samplers, each its own output accessor, all sharing one input accessor: 625 accessors
    repairs = [Repair(stride, f"/animations/0/samplers/{s}", "x", accessors=frozenset({0, s + 1})) for s in range(624)]
    repairs += [Repair("ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION", "/a/0/samplers/1/output", "y", 3),
                Repair("ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION", "/a/0/samplers/2/output", "y", 4)]
    assert repair_notes(repairs) == [
        "repaired 7 non-unit rotation keys in 2 channel(s) (divided by their length)",
        "repaired 625 animation accessors with byteStride (written tightly packed)"]
    assert repair_notes([]) == []


def test_force_writes_a_file_without_the_errors(tmp_path, validate):
    src = INVALID / "magnum-GltfImporter-animation" / "animation-patching.gltf"
    plain = {r.code for r in load_checked(src)[1]}
    assert plain == {"ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION",
                     "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"}  # flips only with force
    scene, repairs = load_checked(src, force=True)
    codes = {r.code for r in repairs}
    assert codes == {"ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION",
                     "TWEENKIT_ROTATION_HEMISPHERE_FLIP", "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS"}
    out = tmp_path / "fixed.glb"
    save(scene, out)  # not resampled: the repaired tracks are written as they are
    report = validate([out])[str(out)]
    assert [m for m in report["messages"] if animation_code(m["code"], m["pointer"])] == []
    assert check_file(out).status == "passed"
    assert not any(f.code == "TWEENKIT_ROTATION_HEMISPHERE_FLIP" for f in check_file(out).findings)


def test_force_cannot_repair_everything(tmp_path):
    for p, why in ((rotation_file(tmp_path, "a.gltf", times=(0.0, 1.0, 0.5)), "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"),
                   (rotation_file(tmp_path, "b.gltf", times=(-1.0, 0.0, 1.0)),
                    "ACCESSOR_ANIMATION_INPUT_NEGATIVE.*no single right repair")):
        for force in (False, True):
            with pytest.raises(InputError, match=why):
                load_checked(p, force=force)
    assert set(REPAIRABLE) == {"ACCESSOR_ANIMATION_SAMPLER_OUTPUT_NON_NORMALIZED_QUATERNION",
                               "ANIMATION_SAMPLER_INPUT_ACCESSOR_WITHOUT_BOUNDS",
                               "ANIMATION_SAMPLER_ACCESSOR_WITH_BYTESTRIDE"}


def test_force_unflips_without_changing_the_curve(tmp_path):
    q = quats_about_y([0, 60, 120, 180, 240])
    q[1::2] *= -1
    p = rotation_file(tmp_path, quats=q, times=(0, 1, 2, 3, 4))
    scene, repairs = load_checked(p)
    assert repairs == []  # a warning is not refused, and not repaired without force
    assert [r.code for r in load_checked(p, force=True)[1]] == ["TWEENKIT_ROTATION_HEMISPHERE_FLIP"]
    fixed, repairs = repair_scene(scene, flips=True)
    assert [r.code for r in repairs] == ["TWEENKIT_ROTATION_HEMISPHERE_FLIP"]
    a, b = scene.animations[0].channels[0].track, fixed.animations[0].channels[0].track
    t = np.linspace(0, 4, 97)
    va, vb = a.evaluate(t), b.evaluate(t)
    assert np.allclose(np.abs(np.einsum("ij,ij->i", va, vb)), 1, atol=1e-12)
    assert np.all(np.einsum("ij,ij->i", b.values[1:], b.values[:-1]) >= 0)


def test_usd_and_clean_files_are_not_touched(tmp_path):
    p = rotation_file(tmp_path)
    scene, repairs = load_checked(p, force=True)
    assert repairs == [] and scene.animations[0].channels[0].track is \
        scene.document.original_tracks[(0, 0)]
