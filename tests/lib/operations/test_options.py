"""The options classes: one validation path (tweenkit.values), one name and unit per knob, and
the resample summary as data."""
from __future__ import annotations

from functools import partial

from dataclasses import fields

import pytest
from helpers import rotation_file

import tweenkit as tk
from tweenkit.errors import BadValue
from tweenkit.operations.resample import AnimationResample, ChannelResample


OPTIONS = [tk.ResampleOptions, tk.ReduceOptions, tk.CheckOptions, tk.CompareOptions, tk.GimbalOptions]


@pytest.mark.parametrize("cls", OPTIONS, ids=lambda c: c.__name__)
def test_every_field_has_its_check_and_the_defaults_pass_it(cls):
    nested = {f.name for f in fields(cls) if hasattr(f.default, "validated") or f.name == "resample"}
    assert set(cls.CHECKS) | nested == {f.name for f in fields(cls)}
    assert cls().validated() == cls().validated().validated()


@pytest.mark.parametrize("cls", [tk.ReduceOptions, tk.CheckOptions, tk.CompareOptions], ids=lambda c: c.__name__)
def test_max_angle_is_degrees_up_to_180_everywhere(cls):
    if cls is tk.CheckOptions:  # check's thresholds judge a resample: they need its rate
        cls = partial(cls, tk.ResampleOptions(fps=30))
    assert cls(max_angle_deg=180).validated().max_angle_deg == 180.0
    with pytest.raises(BadValue, match=r"^`max_angle_deg` must be at most 180 degrees, got 180.5$"):
        cls(max_angle_deg=180.5).validated()
    with pytest.raises(BadValue, match=r"^`max_angle_deg` must be a non-negative number, got -1$"):
        cls(max_angle_deg=-1).validated()


def test_check_options_hold_resample_options():
    bad = tk.CheckOptions(tk.ResampleOptions(fps=0))
    with pytest.raises(BadValue, match=r"^`fps` must be a positive number, got 0$"):
        bad.validated()
    assert tk.CheckOptions(tk.ResampleOptions(euler_order="zyx")).validated().resample.euler_order == "ZYX"


def test_shell_distance_is_positive_everywhere():
    for cls in (tk.ReduceOptions, tk.CheckOptions, tk.CompareOptions):
        with pytest.raises(BadValue, match=r"^`shell_distance` must be a positive number, got 0$"):
            cls(shell_distance=0).validated()


def test_compare_limits():
    o = tk.CompareOptions(max_angle_deg=1.0, max_weight=0.1)
    assert o.exceeded({"max_angle_deg": 1.5}) and not o.exceeded({"max_angle_deg": 1.0, "max_weight_error": None})
    assert o.exceeded({"max_weight_error": 0.2}) and not tk.CompareOptions().exceeded({"max_angle_deg": 179.0})


def test_resample_summary_is_dataclasses(tmp_path):
    scene = tk.load(rotation_file(tmp_path))
    _, summary = tk.resample(scene, tk.ResampleOptions(fps=4))
    (a,) = summary.animations
    assert isinstance(a, AnimationResample) and a.frames == 5 and (a.start, a.end) == (0.0, 1.0)
    (c,) = summary.channels
    assert isinstance(c, ChannelResample) and c.path == "rotation" and (c.keys_in, c.keys_out) == (3, 5)
    assert summary.keys_in == 3 and summary.keys_out == 5
    d = summary.to_dict()
    assert d["animations"][0]["channels"][0]["keys_out"] == 5 and d["fps"] == 4.0


def test_one_name_each_in_the_public_api():
    for gone in ("analyze", "reduce"):
        assert not hasattr(tk, gone)
    from tweenkit.measurement import gimbal
    from tweenkit.operations import reduce

    assert not hasattr(gimbal, "analyze") and not hasattr(reduce, "reduce")
    assert tk.find_gimbal is gimbal.find_gimbal and tk.reduce_scene is reduce.reduce_scene
