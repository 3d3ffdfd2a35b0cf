"""The one matching rule: unique name, then path, then index of same-shaped hierarchies;
what meets nothing is listed, never measured against a stranger."""
from __future__ import annotations

import json

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from helpers import CORPUS, require_module

import tweenkit as tk
from tweenkit.measurement.matching import node_map, unmatched_channels


def _file(tmp_path, name, names, parents, angles=(0, 90)):
    """Nodes named ``names`` under ``parents`` (None: a root); each node rotates 0 -> angles[-1]
    about Y, node k scaled by k + 1 so a wrong pairing shows."""
    b = Builder()
    for nm in names:
        b.node(**({} if nm is None else {"name": nm}))
    for k, par in enumerate(parents):
        if par is not None:
            b.doc["nodes"][par].setdefault("children", []).append(k)
    t = b.accessor(np.array([0.0, 1.0]), minmax=True)
    chans = [(k, "rotation", t, b.accessor(quats_about_y(np.array(angles) * (k + 1))), "LINEAR")
             for k in range(len(names))]
    b.animation(chans, name="clip")
    return tk.load(b.write(tmp_path / name))


def test_unique_names_pair_whatever_the_order(tmp_path):
    ref = _file(tmp_path, "a.gltf", ["hip", "knee", "foot"], [None, 0, 1])
    cand = _file(tmp_path, "b.gltf", ["foot", "hip", "knee"], [2, None, 1])
    assert node_map(ref, cand) == {0: 1, 1: 2, 2: 0}


def test_duplicate_names_pair_by_path(tmp_path):
    ref = _file(tmp_path, "a.gltf", ["L", "R", "end", "end"], [None, None, 0, 1])
    cand = _file(tmp_path, "b.gltf", ["R", "L", "end", "end"], [None, None, 0, 1])
    assert node_map(ref, cand) == {0: 1, 1: 0, 2: 3, 3: 2}


def test_unnamed_nodes_pair_by_index_only_in_the_same_shape(tmp_path):
    ref = _file(tmp_path, "a.gltf", [None, None, None], [None, 0, 0])
    same = _file(tmp_path, "b.gltf", [None, None, None], [None, 0, 0])
    assert node_map(ref, same) == {0: 0, 1: 1, 2: 2}
    other = _file(tmp_path, "c.gltf", [None, None, None], [None, 0, 1])  # a chain, not a fork
    met = node_map(ref, other)
    assert met == {0: 0, 1: 1}  # the root, and its first child: the paths #0 and #0/#0 are on both sides
    unmatched = unmatched_channels(ref, other, met)
    assert {(u["side"], u["node"]) for u in unmatched} == {("reference", "node_2"), ("candidate", "node_2")}
    report = tk.measure(ref, other)
    assert {c.node_index for c in report.channels} == {0, 1}  # node 2 (a sibling there, a grandchild here) is not
    assert report.summary["unmatched"] == 2


def test_compare_exits_1_on_unmatched_channels_unless_ignored(tmp_path, capsys):
    from helpers import run_cli

    _file(tmp_path, "a.gltf", ["hip", "knee"], [None, 0])
    _file(tmp_path, "b.gltf", ["hip", "elbow"], [None, 0])
    a, b = tmp_path / "a.gltf", tmp_path / "b.gltf"
    code, out, _ = run_cli(capsys, "compare", a, b, "--format", "json")
    data = json.loads(out)
    assert code == 1 and data["summary"]["unmatched"] == 2
    assert {(u["side"], u["node"]) for u in data["unmatched"]} == {("reference", "knee"), ("candidate", "elbow")}
    code, out, _ = run_cli(capsys, "compare", a, b)
    assert code == 1 and "unmatched: 2 channel(s) have no counterpart" in out
    for fmt in ("csv", "markdown"):
        code, out, _ = run_cli(capsys, "compare", a, b, "--format", fmt)
        assert code == 1 and "knee" in out and "elbow" in out and "no counterpart" in out
    code, out, _ = run_cli(capsys, "compare", a, b, "--ignore-unmatched", "knee", "--ignore-unmatched", "el*")
    assert code == 0 and "2 ignored" in out


@pytest.mark.parametrize("name", ["RiggedSimple/RiggedSimple.gltf", "Wizard/Wizard.glb", "Girl/girl.glb",
                                  "BoxAnimated/BoxAnimated.glb", "AnimatedMorphCube/AnimatedMorphCube.glb"])
def test_a_gltf_meets_its_own_usd_conversion_channel_for_channel(tmp_path, name):
    require_module("pxr")
    from tweenkit.pipelines.convert import convert

    src = CORPUS / "gltf" / name
    usd = tmp_path / "x.usda"
    convert(src, usd)
    report = tk.measure(tk.load(src), tk.load(usd))
    assert report.unmatched == [] and report.summary["unmatched"] == 0
    assert (report.summary["max_angle_deg"] or 0) < 1e-3 and (report.summary["max_weight_error"] or 0) < 1e-4
    assert report.channels


def test_blend_shape_weights_are_read_and_resampled_in_usd(tmp_path):
    """A UsdSkel blend-shape animation is a ``weights`` channel of the mesh's node; resampling the
    stage writes its blendShapeWeights again, and compare measures them."""
    require_module("pxr")
    from tweenkit.pipelines.convert import convert

    usd = tmp_path / "cube.usda"
    convert(CORPUS / "gltf" / "AnimatedMorphCube" / "AnimatedMorphCube.glb", usd)
    scene = tk.load(usd)
    (ch,) = [c for a in scene.animations for c in a.channels]
    assert ch.path == "weights" and ch.track.values.shape[1] == 2
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=10))
    out = tmp_path / "cube10.usda"
    tk.save(new, out)
    back = tk.load(out)
    (ch10,) = [c for a in back.animations for c in a.channels]
    assert ch10.track.keys == new.animations[0].channels[0].track.keys < ch.track.keys
    report = tk.measure(scene, back)
    assert report.summary["unmatched"] == 0 and 0 < report.summary["max_weight_error"] < 0.2


@pytest.mark.parametrize("name", ["AssetGenerator_Animation_NodeMisc/Animation_NodeMisc_07.gltf",
                                  "BlenderIO_07_nla-anim/07_nla-anim.gltf"])
def test_every_clip_of_a_converted_stage_meets_its_gltf_animation(tmp_path, name):
    """convert keeps several animations as the variants of one variant set; compare reads each
    clip by its glTF name."""
    require_module("pxr")
    from tweenkit.pipelines.compare import compare_files
    from tweenkit.pipelines.convert import convert

    src = CORPUS / "gltf" / name
    usd = tmp_path / "x.usda"
    convert(src, usd, fps=24)
    data = compare_files(src, usd).data
    assert data["unmatched"] == [] and data["summary"]["unmatched"] == 0
    assert len({c["animation"] for c in data["channels"]}) == len(tk.load(src).animations) > 1


def test_paths_pair_a_chain_far_deeper_than_the_call_stack(tmp_path):
    """An unnamed 3,000-node chain in two files: each node pairs with its twin by path (the
    numbered paths of a shared table, not strings of 3,000 names), and the two unnamed
    roots of a second tree meet by their place among the roots."""
    from tweenkit.measurement.matching import _paths

    n = 3000
    names, parents = [None] * n, [None] + list(range(n - 1))
    a = _file(tmp_path, "a.gltf", names, parents)
    b = _file(tmp_path, "b.gltf", names, parents)
    table: dict = {}
    pa, pb = _paths(a, table), _paths(b, table)
    assert pa == pb and len(set(pa)) == n
    assert node_map(a, b) == {i: i for i in range(n)}
    # A renamed node changes the path of every node below it, and only those.
    b.nodes[10].name = "renamed"
    assert [x == y for x, y in zip(pa, _paths(b, table))] == [True] * 10 + [False] * (n - 10)
