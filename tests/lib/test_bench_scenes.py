"""Adversarial scenes from shared/bench/make_scene.py: q/-q flips and near-gimbal paths."""
from __future__ import annotations

import numpy as np
import pytest
from helpers import make_scene, run_validator

import tweenkit as tk
from tweenkit.maths import quat as Q

#: float32 storage of the written keys bounds agreement at ~1e-5 degrees.
KEY_TOL_DEG = 1e-3


@pytest.fixture(scope="module")
def scenes(tmp_path_factory):
    d = tmp_path_factory.mktemp("bench")
    common = ["--nodes", "12", "--keys", "120", "--duration", "4", "--seed", "3", "--gimbal-every", "3"]
    return {"plain": make_scene(d, "plain.glb", *common),
            "flips": make_scene(d, "flips.glb", *common, "--flips")}


@pytest.mark.parametrize("method", ["auto", "slerp", "lerp", "euler"])
def test_flips_do_not_change_the_result(scenes, tmp_path, method):
    outs = {}
    for name, path in scenes.items():
        new, _ = tk.resample(tk.load(path), tk.ResampleOptions(fps=30, method=method, euler_order="ZYX"))
        outs[name] = tk.save(new, tmp_path / f"{name}.glb").files[-1]
    reps = run_validator(outs.values())
    for out in outs.values():
        assert reps[str(out)]["numErrors"] == 0, reps[str(out)]
    plain, flips = (tk.load(outs[k]).animations[0].channels for k in ("plain", "flips"))
    for a, b in zip(plain, flips):
        assert np.degrees(Q.angle(a.track.values, b.track.values)).max() < KEY_TOL_DEG
        q = b.track.values
        assert np.all(np.sum(q[1:] * q[:-1], axis=1) >= 0), "output must not alternate hemispheres"


def test_auto_equals_the_spec_curve_on_flips_and_gimbal(scenes, tmp_path):
    src = tk.load(scenes["flips"])
    new, _ = tk.resample(src, tk.ResampleOptions(fps=48))
    back = tk.load(tk.save(new, tmp_path / "o.glb").files[-1])
    for a, b in zip(src.animations[0].channels, back.animations[0].channels):
        ref = a.track.evaluate(b.track.times)
        assert np.degrees(Q.angle(ref, b.track.values)).max() < KEY_TOL_DEG, a.where


def test_euler_method_hits_the_keys_near_gimbal_lock(scenes):
    src = tk.load(scenes["plain"])
    gimbal = [c for c in src.animations[0].channels if src.node_name(c.node).endswith("_gimbal")]
    assert gimbal
    # Resample at the source's own key times: every output is a key, so all methods agree.
    from tweenkit.model.track_grid import resample_track

    for ch in gimbal:
        for order in ("ZYX", "XYZ"):
            out, how = resample_track(ch.track, ch.track.times, "euler", order)
            assert how == "euler"
            assert np.degrees(Q.angle(out.values, ch.track.values)).max() < KEY_TOL_DEG
