"""The one request shape of every pipeline (tweenkit.pipelines.request): the options' type picks
the pipeline, Loading is applied and restored, outputs are refused before any work, and the
page's wording never rewrites the results."""
from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

import tweenkit as tk
from helpers import require_module, rotation_file, run_validator
from tweenkit.budget import max_samples as current_limit
from tweenkit.io.files.resources import URI_ROOT_ENV
from tweenkit.pipelines.request import PIPELINES, Loading, Request, run

ROOT = Path(__file__).resolve().parents[3]
SAMPLES = ROOT / "samples"
TANK = SAMPLES / "tank.gltf"


def test_every_pipeline_has_one_options_class_and_one_run():
    import importlib

    for options, module in PIPELINES.items():
        m = importlib.import_module(f"tweenkit.pipelines.{module}")
        assert callable(m.run), module
        cls = getattr(tk, options)  # each options class is public
        assert Request((TANK,), cls()).pipeline == module
    with pytest.raises(tk.UsageError, match="Expected the options of a pipeline"):
        run(Request((TANK,), tk.ResampleOptions()))


def test_loading_is_validated_applied_and_restored(tmp_path, monkeypatch):
    monkeypatch.delenv(URI_ROOT_ENV, raising=False)
    with pytest.raises(tk.UsageError, match=r"^`uri_root` .*: not a folder$"):
        Loading(uri_root=str(tmp_path / "none")).validated()
    with pytest.raises(tk.UsageError, match="`max_samples`"):
        Loading(max_samples=0).validated()
    loading = Loading(uri_root=str(tmp_path), max_samples=1234).validated()
    before = current_limit()
    with loading.applied():
        assert os.environ[URI_ROOT_ENV] == os.path.realpath(tmp_path) and current_limit() == 1234
    assert URI_ROOT_ENV not in os.environ and current_limit() == before


def test_the_budget_of_the_request_refuses_the_work(tmp_path):
    out = tmp_path / "o.glb"
    request = Request((TANK,), tk.ResampleJob(tk.ResampleOptions(fps=240)), output=out,
                      loading=Loading(max_samples=10))
    with pytest.raises(tk.InputError, match="max_samples"):
        run(request)
    assert not out.exists()


@pytest.mark.parametrize("fields, text", [
    ({}, "give `output` OUTPUT, or `in_place`"),
    ({"output": TANK}, "refusing to overwrite the input; use `in_place`"),
    ({"output": Path("o.glb"), "in_place": True}, "`in_place` and `output` name different files"),
    ({"output": Path("o.glb"), "report": TANK}, "refusing to overwrite an input file"),
    ({"output": Path("o.glb"), "report": Path("o.glb")}, "two outputs of this command name the same file"),
])
def test_single_file_outputs_are_refused_before_the_work(tmp_path, monkeypatch, fields, text):
    monkeypatch.chdir(tmp_path)
    before = TANK.read_bytes()
    for options in (tk.ResampleJob(), tk.ReduceOptions()):
        with pytest.raises(tk.TweenkitError, match=text):
            run(Request((TANK,), options, **fields))
    assert TANK.read_bytes() == before and list(tmp_path.iterdir()) == []


def test_side_outputs_are_guarded_for_every_pipeline(tmp_path):
    src = rotation_file(tmp_path, "a.gltf")
    for options in (tk.CheckOptions(), tk.GimbalOptions()):
        with pytest.raises(tk.TweenkitError, match="a.gltf"):
            run(Request((src,), options, report=src))
    with pytest.raises(tk.TweenkitError, match="a.gltf"):
        run(Request((TANK, src), tk.CompareOptions(), report=src))
    with pytest.raises(tk.UsageError, match="`html` .*: folder .* does not exist"):
        require_module("matplotlib")
        run(Request((src,), tk.CheckOptions(), html=tmp_path / "none" / "p.html"))


def test_each_pipeline_runs_from_one_request(tmp_path):
    one = run(Request((TANK,), tk.ResampleJob(tk.ResampleOptions(fps=24)), output=tmp_path / "r.glb",
                      report=tmp_path / "r.json"))
    assert one.summary.fps == 24 and one.report is not None and one.written.files == [tmp_path / "r.glb"]
    tree = run(Request((SAMPLES,), tk.ResampleJob(suffix=".glb"), output=tmp_path / "tree"))
    assert isinstance(tree, tk.ResampledTree) and {r.status for r in tree.results} == {"ok"}
    assert sorted(p.name for p in (tmp_path / "tree").iterdir()) == ["flip_demo.glb", "gimbal_demo.glb", "tank.glb"]
    reduced = run(Request((tmp_path / "r.glb",), tk.ReduceOptions(), output=tmp_path / "d.glb"))
    assert reduced.summary.bound_met and reduced.summary.keys_out < reduced.summary.keys_in
    checked = run(Request((SAMPLES,), tk.CheckOptions(resample=tk.ResampleOptions(fps=30))))
    assert checked.files == 3 and checked.summary["files"] == 3 and checked.stats.items == 3
    compared = run(Request((TANK, tmp_path / "d.glb"), tk.CompareOptions()))
    assert compared.data["summary"]["max_angle_deg"] <= 0.05
    gimbal = run(Request((SAMPLES / "gimbal_demo.gltf",), tk.GimbalOptions()))
    assert gimbal.flagged and gimbal.files == 1
    usd = tmp_path / "c.usda"
    converted = run(Request((TANK,), tk.ConvertOptions(), output=usd))
    assert converted.files == [usd] and usd.read_text().startswith("#usda")
    report = run_validator([tmp_path / "r.glb", tmp_path / "d.glb"])
    assert all(r["numErrors"] == 0 for r in report.values()), report


def test_the_page_is_worded_and_the_results_are_not(tmp_path):
    require_module("matplotlib")
    src = rotation_file(tmp_path, "a.gltf", times=(0.0, 0.5, 0.5))  # non-increasing times: an error

    def wording(text):
        return text.replace("`", "<<").upper()

    page = tmp_path / "p.html"
    done = run(Request((src,), tk.CheckOptions(), html=page, wording=wording))
    messages = [f.message for r in done.results for f in r.findings] + [r.error or "" for r in done.results]
    assert messages and not any("<<" in m for m in messages)
    text = page.read_text()
    shown = [m for m in messages if m]
    assert any(wording(m).split(":")[-1].strip()[:20] in text for m in shown)


def test_a_cluster_request_makes_its_inputs_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    request = Request(("a.glb",), tk.CheckOptions(), scheduler="tcp://127.0.0.1:1").validated()
    assert request.inputs == (str(tmp_path / "a.glb"),)
    json.dumps([str(p) for p in request.inputs])
