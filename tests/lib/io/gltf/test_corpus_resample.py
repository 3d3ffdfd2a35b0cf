"""Every animated glTF in shared/corpus/gltf, resampled at two frame rates.

Each output must pass the Khronos validator with no errors and no warning the
source did not already have, and every written key must equal the source
curve (glTF Appendix C) at its frame time: rotations within 1e-3 degrees,
other paths within 1e-5 of the value's scale (float32 quantization only).
"""
from __future__ import annotations

import json
from collections import Counter

import numpy as np
import pytest
from helpers import CORPUS, corpus_gltf_files, run_validator

import tweenkit as tk
from tweenkit.maths import quat as Q

FPS = (24, 60)
FILES = corpus_gltf_files()
#: float32 storage of a unit quaternion costs ~6e-6 degrees; 1e-3 is the issue's bound.
MAX_ROTATION_DEG = 1e-3
#: float32 has 24 bits: relative error 6e-8; allow generous headroom for lerp rounding.
MAX_RELATIVE = 1e-5


def _id(p):
    return str(p.relative_to(CORPUS / "gltf"))


@pytest.fixture(scope="module")
def resampled(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("corpus")
    results = {}
    for src in FILES:
        scene = tk.load(src)
        for fps in FPS:
            out = out_dir / f"{src.stem}_{fps}.glb"
            new, summary = tk.resample(scene, tk.ResampleOptions(fps=fps))
            tk.save(new, out)
            results[(src, fps)] = (scene, out, summary)
    reports = run_validator([o for _, o, _ in results.values()] + FILES)
    return results, reports


def test_corpus_is_there():
    assert len(FILES) == 44, [str(f) for f in FILES]


def _warnings(report):
    return Counter(m["code"] for m in report["messages"] if m["severity"] == 1)


@pytest.mark.parametrize("fps", FPS)
@pytest.mark.parametrize("src", FILES, ids=_id)
def test_resampled_output_is_valid_and_exact(src, fps, resampled):
    results, reports = resampled
    scene, out, summary = results[(src, fps)]
    rep = reports[str(out)]
    assert rep["numErrors"] == 0, rep["messages"]
    new_warnings = _warnings(rep) - _warnings(reports[str(src)])
    assert not new_warnings, rep["messages"]

    back = tk.load(out)
    assert len(back.animations) == len(scene.animations)
    raw = json.loads(json.dumps(back.document.raw))
    for a_src, a_out, a_raw in zip(scene.animations, back.animations, raw.get("animations", [])):
        assert len(a_out.channels) == len(a_src.channels)
        assert len(a_out.passthrough) == len(a_src.passthrough)
        resampled_inputs = {a_raw["samplers"][a_raw["channels"][int(c.where.rsplit("/", 1)[1])]["sampler"]]["input"]
                            for c in a_out.channels}
        assert len(resampled_inputs) <= 1, "channels of one animation must share one time accessor"
        for c_src, c_out in zip(a_src.channels, a_out.channels):
            assert (c_out.node, c_out.path, c_out.pointer) == (c_src.node, c_src.path, c_src.pointer)
            t = c_out.track.times
            assert t[0] == pytest.approx(a_src.start, abs=1e-6)
            assert t[-1] == np.float32(a_src.end)
            if len(t) > 2:
                assert np.allclose(np.diff(t[:-1]), 1 / fps, atol=1e-4)
            expect = "STEP" if c_src.track.interpolation == "STEP" else "LINEAR"
            assert c_out.track.interpolation == expect
            ref = c_src.track.evaluate(t)
            if c_src.path == "rotation":
                err = np.degrees(Q.angle(ref, c_out.track.values)).max()
                assert err <= MAX_ROTATION_DEG, (c_src.where, err)
                raw_q = c_out.track.values
                assert np.all(np.abs(np.linalg.norm(raw_q, axis=1) - 1) < 1e-6)
                assert np.all(np.sum(raw_q[1:] * raw_q[:-1], axis=1) >= 0)
            else:
                scale = max(1.0, float(np.abs(ref).max()))
                assert np.abs(ref - c_out.track.values).max() <= MAX_RELATIVE * scale, c_src.where


def test_pointer_cubic_and_step_files_are_covered():
    by_name = {p.name: p for p in FILES}
    ptr = tk.load(by_name["24_animation_pointer.gltf"]).animations[0]
    kinds = Counter(c.path for c in ptr.channels if c.pointer)
    assert kinds == {"rotation": 15, "translation": 6, "scale": 1, "weights": 1}
    assert len(ptr.passthrough) == 47  # materials, cameras, lights, mesh weights
    cubic = tk.load(by_name["01_cs_rotate.gltf"]).animations[0].channels[0].track
    assert cubic.interpolation == "CUBICSPLINE" and cubic.rotation
    step = tk.load(by_name["colored_cube_animated.glb"]).animations[0].channels
    assert {c.track.interpolation for c in step} == {"STEP"}
