"""io/usd/clips: the customData walk and the variants × prims bound."""
from __future__ import annotations

import pytest

from helpers import require_module

require_module("pxr")

from hostile.usd_values_cases import deep_custom_data, many_variants  # noqa: E402
from tweenkit import io as tio  # noqa: E402
from tweenkit.errors import InputError  # noqa: E402
from tweenkit.io.usd import clips as usd_clips  # noqa: E402
from tweenkit.io.usd.clips import MAX_CUSTOM_DEPTH, _flat  # noqa: E402
from tweenkit.io.usd.read import every_clip  # noqa: E402


def _nested(depth):
    d = {"leaf": 1}
    for i in range(depth - 1):
        d = {f"d{i}": d, "x": i}
    return d


def test_flat_joins_key_paths_in_order():
    d = {"a": 1, "b": {"c": 2, "d": {"e": 3}}, "f": 4}
    assert list(_flat(d)) == [("a", 1), ("b:c", 2), ("b:d:e", 3), ("f", 4)]


def test_flat_reads_up_to_the_bound_without_recursion():
    got = dict(_flat(_nested(MAX_CUSTOM_DEPTH)))
    assert len(got) == MAX_CUSTOM_DEPTH
    with pytest.raises(InputError, match=f"more than {MAX_CUSTOM_DEPTH} deep"):
        dict(_flat(_nested(MAX_CUSTOM_DEPTH + 1), "f.usda", "/Root"))


def test_deep_custom_data_is_refused_naming_the_prim(tmp_path):
    path = deep_custom_data(tmp_path)
    with pytest.raises(InputError) as e:
        every_clip(tio.load(path))
    assert str(e.value).startswith(f"{path}: /Root: customData nests")


def test_variants_out_of_proportion_are_refused_before_composing(tmp_path, monkeypatch):
    path = many_variants(tmp_path, variants=20, prims=50)
    scene = tio.load(path)
    monkeypatch.setattr(usd_clips, "MIN_READINGS", 100)
    assert path.stat().st_size // usd_clips.READING_BYTES < 20 * 51
    with pytest.raises(InputError, match=r"/Root: 20 clip variants × 51 prims"):
        every_clip(scene)
    monkeypatch.setattr(usd_clips, "MIN_READINGS", 20 * 51)  # at the bound: read
    clips = every_clip(scene)
    assert len(clips.animations) == 20
    assert [a.source["variant"] for a in clips.animations] == [f"v{k}" for k in range(20)]
