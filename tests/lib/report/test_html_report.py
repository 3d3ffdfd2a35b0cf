"""The --html pages, by job: the curves behind the plots (tweenkit.measurement.plot_curves), the
figures (tweenkit.report.figure), the per-file figure jobs (tweenkit.pipelines.figures) and the
self-contained page (tweenkit.report.html).

The page in a real browser is tested in tests/cli/test_cli_batch.py (headless Chromium).
"""
from __future__ import annotations

import base64
import json
import re
import shutil
import time
from pathlib import Path

import numpy as np
import pytest

from tweenkit import load, resample
from tweenkit.measurement.gimbal import find_gimbal
from tweenkit.measurement.metrics import measure
from tweenkit.operations.resample import ResampleOptions
from tweenkit.pipelines.check import CheckOptions, FileResult, check_files, summarize
from tweenkit.measurement import plot_curves as C
from tweenkit.report import ranking as R
from tweenkit.pipelines import figures as PF
from tweenkit.report import figure as F
from tweenkit.report import html as H

from helpers import morph_file

ROOT = Path(__file__).resolve().parents[3]
SAMPLES = ROOT / "samples"
TANK = SAMPLES / "tank.gltf"
DEMO = SAMPLES / "gimbal_demo.gltf"
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def tank5():
    scene = load(TANK)
    new, _ = resample(scene, ResampleOptions(fps=5))
    return scene, new, measure(scene, new).to_dict()


def _no_outside_references(page: str):
    assert "<script" not in page.lower() and "<link" not in page.lower() and "@import" not in page
    refs = re.findall(r"""\b(?:src|href)\s*=\s*["']([^"']{0,8})""", page)
    assert refs and all(r.startswith(("data:", "#")) for r in refs), "only data: URIs and #anchors"
    assert not re.search(r"""\b(?:src|href)\s*=\s*[^"'\s>]""", page), "every reference is quoted"
    assert "http://" not in page and "https://" not in page


def _table(page: str, css: str) -> str:
    start = page.index(f'<table class="{css}">')
    return page[start:page.index("</table>", start)]


def test_rotation_curves_reproduce_the_reported_error(tank5):
    scene, new, report = tank5
    rot = [c for c in report["channels"] if c["path"] == "rotation"]
    assert len(rot) == 6
    for c in rot:
        cv = C.rotation_curves(scene, new, c["animation_index"], c["node_index"], extra_times=[c["worst_time"]])
        assert cv.error.max() == pytest.approx(c["max_angle_deg"], abs=1e-9)
        assert cv.times[int(np.argmax(cv.error))] == pytest.approx(c["worst_time"], abs=1e-9)
        assert cv.times[0] == 0.0 and cv.times[-1] == 2.0 and np.all(np.diff(cv.times) > 0)
        # Keys are marked where they are: 3 or 9 source keys, 11 frames at 5 fps over 2 s.
        assert len(cv.source_keys) == c["keys_in"] and len(cv.candidate_keys) == c["keys_out"] == 11
        # The candidate is drawn on the source's branch: its angles differ by at most the error.
        far = cv.margin > 20
        assert np.abs(cv.candidate - cv.source)[far].max() <= cv.error.max() + 1e-6


def test_gimbal_curves_match_the_findings():
    scene = load(DEMO)
    (f,) = find_gimbal(scene)
    cv = C.gimbal_curves(scene, f.animation_index, f.where, f.order, lock_margin=f.margin_deg)
    # The plot draws the dense samples; the finding is the continuous curve's (closed form on slerp
    # arcs), at most the samples' minimum and within the grid's bound below it.
    assert f.min_margin_deg - 1e-9 <= cv.margin.min() <= f.min_margin_deg + 0.05
    assert cv.error.max() == pytest.approx(f.euler_vs_slerp_deg, abs=1e-9)
    assert cv.order == "XYZ" and cv.candidate_label == "--method euler" and len(cv.source_keys) == scene.animations[0].channels[0].track.keys
    with pytest.raises(LookupError):
        C.gimbal_curves(scene, 0, "/animations/0/channels/99", "XYZ")


def test_figures_are_embedded_png_or_inline_svg(tank5):
    scene, new, report = tank5
    cv = C.rotation_curves(scene, new, 0, report["channels"][0]["node_index"])
    png = F.figure(cv, "png", alt="a <b> c")
    assert png.startswith('<img class="plot-img"') and 'alt="a &lt;b&gt; c"' in png
    data = base64.b64decode(re.search(r'base64,([^"]+)"', png).group(1))
    assert data[:8] == PNG_SIGNATURE
    svg = F.figure(cv, "svg")
    assert svg.startswith("<svg ") and "<?xml" not in svg and "DOCTYPE" not in svg and svg.rstrip().endswith("</svg>")
    with pytest.raises(ValueError):
        F.figure(cv, "gif")


def test_check_page_ranks_plots_and_tables(tmp_path):
    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    opts = CheckOptions(ResampleOptions(fps=5, method="slerp"), max_angle_deg=0.5)
    results = check_files([TANK, SAMPLES / "flip_demo.gltf", bad], opts)
    keys = R.plot_keys_check(R.check_ranking(results), 3)
    assert [k[0] for k in keys] == [str(TANK)] * 3  # the tank's three worst channels come first
    figures = {}
    for (f, ks), figs in zip(PF.plot_jobs(keys), [PF.check_figures(j, opts) for j in PF.plot_jobs(keys)]):
        figures.update({(f, *k): v for k, v in figs.items()})
    page = H.check_page(results, summarize(results), figures, plot_top=3, options=opts)
    assert page.startswith("<!DOCTYPE html>") and page.count('<figure class="plot"') == 3
    assert page.count('<img class="plot-img"') == 3 and "plot unavailable" not in page
    assert "--fps 5 --method slerp --max-angle 0.5" in page and "invalid JSON" in page
    channels = sum(len(r.channels) for r in results)
    table = _table(page, "channels")
    assert table.count("<tr>") == channels + 1 and table.count('href="#plot-') == 3
    # Worst first: the first plot is the tank's turret at 9 degrees.
    first = page[page.index('id="plot-1"'):page.index('id="plot-2"')]
    assert "turret" in first and "max 9°" in first
    _no_outside_references(page)


def _cells(row_html: str) -> list[str]:
    return [re.sub(r"<[^>]+>", "", c) for c in re.findall(r"<td[^>]*>(.*?)</td>", row_html)]


def test_weights_on_the_check_and_compare_pages(tmp_path):
    src = morph_file(tmp_path)
    opts = CheckOptions(ResampleOptions(fps=1, method="slerp"), max_weight=0.5)
    results = check_files([src, TANK], opts)
    page = H.check_page(results, summarize(results), {}, plot_top=0, options=opts)
    assert "--max-weight 0.5" in page
    (ch,) = next(r for r in results if r.file == str(src)).channels  # results are by path: where is tmp_path?
    row = next(r for r in _table(page, "channels").split("<tr>") if ">weights<" in r)
    cells = _cells(row)
    assert cells[-5:-1] == ["1", f"{ch['mean_weight_error']:.4g}", f"{ch['rms_weight_error']:.4g}", "1"]
    assert cells[6:9] == ["–", "–", "–"]                      # no angle on a weights channel
    files = _cells(next(r for r in _table(page, "files").split("<tr>") if "m.gltf" in r))
    assert files[5] == "–" and files[8] == "1"                # max ° not measured; max weight 1
    scene = load(src)
    new, _ = resample(scene, ResampleOptions(fps=1))
    report = measure(scene, new).to_dict()
    page = H.compare_page(report, {}, plot_top=0)
    assert "<dt>max angle error</dt><dd>–</dd>" in page
    assert "<dt>max weight error</dt><dd>1 (morph / blob target 1 at 0.5 s)</dd>" in page
    cells = _cells(next(r for r in _table(page, "channels").split("<tr>") if ">weights<" in r))
    assert cells[-5:-1] == ["1", f"{ch['mean_weight_error']:.4g}", f"{ch['rms_weight_error']:.4g}", "1"]


def test_names_are_escaped(tmp_path):
    doc = json.loads(DEMO.read_text())
    doc["nodes"][0]["name"] = "<script>alert(1)</script>"
    doc["animations"][0]["name"] = 'a "b" & c'
    (tmp_path / "x.gltf").write_text(json.dumps(doc))
    shutil.copy(SAMPLES / "gimbal_demo.bin", tmp_path / "gimbal_demo.bin")
    findings = find_gimbal(load(tmp_path / "x.gltf"))
    results = [(tmp_path / "x.gltf", findings, None), (tmp_path / "missing.glb", None, "missing.glb: no such file")]
    figures = {}
    for f, figs in zip([j[0] for j in PF.plot_jobs(R.plot_keys_gimbal(R.gimbal_ranking(results), 5))],
                       [PF.gimbal_figures(j) for j in PF.plot_jobs(R.plot_keys_gimbal(R.gimbal_ranking(results), 5))]):
        figures.update({(f, *k): v for k, v in figs.items()})
    page = H.gimbal_page(results, 10.0, figures, plot_top=5)
    assert "<script>" not in page and "&lt;script&gt;alert(1)&lt;/script&gt;" in page
    assert "a &quot;b&quot; &amp; c" in page and page.count('<figure class="plot"') == 1
    assert "missing.glb: no such file" in page
    _no_outside_references(page)


def _fake_channels(n: int, file: str) -> FileResult:
    rng = np.random.default_rng(1)
    chans = []
    for i in range(n):
        a = float(rng.uniform(0, 3))
        chans.append({"animation": "walk", "animation_index": 0, "node": f"bone_{i:04d}", "node_index": i,
                      "path": "rotation", "keys_in": 30, "keys_out": 31, "max_angle_deg": a, "mean_angle_deg": a / 4,
                      "rms_angle_deg": a / 3, "worst_time": 0.5, "max_distance": a / 100, "distance_time": 0.5,
                      "shell_distance": 1.0, "max_value_error": None})
    return FileResult(file, "failed", None, [], chans, {"max_angle_deg": max(c["max_angle_deg"] for c in chans),
                                                        "max_distance": 0.03, "worst": None}, ["walk"])


def test_a_thousand_channels_make_twenty_plots_and_one_table():
    results = [_fake_channels(600, "a/crowd.glb"), _fake_channels(400, "a/b/horde.glb")]
    keys = R.plot_keys_check(R.check_ranking(results), R.DEFAULT_PLOT_TOP)
    fake = '<img class="plot-img" alt="" src="data:image/png;base64,iVBORw0KGgo=">'
    t0 = time.perf_counter()
    page = H.check_page(results, summarize(results), {k[:3]: fake for k in keys})
    assert time.perf_counter() - t0 < 5
    assert page.count('<figure class="plot"') == 20 and page.count('href="#plot-') == 20
    table = _table(page, "channels")
    assert table.count("<tr>") == 1001
    assert len(page) < 1_000_000
    # The plotted ones are the worst twenty, in order.
    angles = sorted((c["max_angle_deg"] for r in results for c in r.channels), reverse=True)[:20]
    shown = [float(x) for x in re.findall(r"rotation: max ([0-9.]+)°", page)]
    assert shown == pytest.approx(angles, rel=1e-3)
    assert "<dt>folder</dt><dd>a</dd>" in page  # names are shown relative to the shared folder


def test_tables_stop_at_a_limit():
    rows = [[str(i)] for i in range(12)]
    out = H.table(["n"], rows, max_rows=10, more="--format json lists them all")
    assert out.count("<tr>") == 11 and "2 more row(s) not shown; --format json lists them all" in out


def test_write_page_is_atomic(tmp_path):
    from tweenkit.errors import OutputError

    target = PF.write_page("<!DOCTYPE html><p>x</p>", tmp_path / "r.html")
    assert target.read_text() == "<!DOCTYPE html><p>x</p>" and [p.name for p in tmp_path.iterdir()] == ["r.html"]
    (tmp_path / "afile").write_text("x")  # a file where a folder would be made
    with pytest.raises(OutputError):
        PF.write_page("x", tmp_path / "afile" / "r.html")


def test_plot_jobs_group_by_file_and_split_for_workers():
    keys = [("b.glb", 0, 1, 0.5), ("a.glb", 0, 2, 0.1), ("b.glb", 0, 3, 0.2), ("b.glb", 1, 4, 0.3)]
    assert PF.plot_jobs(keys) == [("a.glb", ((0, 2, 0.1),)), ("b.glb", ((0, 1, 0.5), (0, 3, 0.2), (1, 4, 0.3)))]
    assert PF.plot_jobs(keys, 2) == [("a.glb", ((0, 2, 0.1),)), ("b.glb", ((0, 1, 0.5), (0, 3, 0.2))),
                                    ("b.glb", ((1, 4, 0.3),))]
    assert PF.plots_per_job("serial", 20, 1) is None and PF.plots_per_job("processes", 20, 2) == 5
    assert PF.plots_per_job("dask", 3, 8) == 2


def _covered_points(fig) -> list[str]:
    """Curve points that a text label or the legend of ``fig`` covers (display coordinates)."""
    renderer = fig.canvas.get_renderer()
    fig.draw(renderer)
    out = []
    for ax in fig.axes:
        boxes = [(t.get_text(), t.get_window_extent(renderer)) for t in ax.texts]
        if ax.get_legend() is not None:
            boxes.append(("legend", ax.get_legend().get_window_extent(renderer)))
        for other in fig.axes:
            for line in other.lines:
                xy = line.get_transform().transform(np.column_stack(line.get_data()).astype(float))
                for label, box in boxes:
                    inside = ((xy[:, 0] > box.x0) & (xy[:, 0] < box.x1) & (xy[:, 1] > box.y0) & (xy[:, 1] < box.y1))
                    if inside.any():
                        out.append(f"{label!r} covers {inside.sum()} point(s) of {line.get_label()!r}")
    return out


def test_no_legend_or_label_covers_a_curve(tank5):
    """The tank's turret (its margin starts at 90° where a label used to sit, top left) and the gimbal
    demo (a full legend, the error's maximum mid-plot)."""
    scene, new, _ = tank5
    demo = load(DEMO)
    (f,) = find_gimbal(demo)
    for cv in (C.rotation_curves(scene, new, 0, 6), C.rotation_curves(scene, new, 0, 2),
               C.gimbal_curves(demo, f.animation_index, f.where, f.order)):
        fig = F.draw_figure(cv)
        ax_e = fig.axes[0]
        legend = ax_e.get_legend().get_window_extent(fig.canvas.get_renderer())
        assert legend.y0 >= ax_e.get_window_extent().y1 - 1            # above the axes, not on them
        assert len(ax_e.get_legend().get_texts()) >= 7
        assert _covered_points(fig) == []
