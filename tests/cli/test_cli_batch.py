"""Batches through main(): folders, bad files, --jobs, --quiet and the progress bar, a real Dask
cluster, --html pages in a real headless Chromium, and resample DIR -o OUTDIR.

Chromium is Debian's ``chromium`` (``.ci/run`` installs it); without it these tests fail, they do
not skip. ``TWEENKIT_CHROMIUM`` may name another binary.
"""
from __future__ import annotations

import html as htmllib
import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import require, sample_tree, run_cli as run

ROOT = Path(__file__).resolve().parents[2]
SAMPLES = ROOT / "samples"
TANK = SAMPLES / "tank.gltf"
CHROMIUM = os.environ.get("TWEENKIT_CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"


@pytest.fixture
def tree(tmp_path):
    """Three good files two levels deep, a broken one, a truncated GLB and an unrelated file."""
    d = sample_tree(tmp_path)
    (d / "vehicles" / "truncated.glb").write_bytes(b"glTF\x02\x00\x00\x00\x10")
    (d / "notes.txt").write_text("not an asset")
    return d


GOOD = ["demos/flip_demo.gltf", "demos/gimbal_demo.gltf", "vehicles/tracked/tank.gltf"]
BAD = ["demos/broken.gltf", "vehicles/truncated.glb"]


# --jobs ---------------------------------------------------------------------------------------------


def test_check_over_a_folder_is_the_same_with_two_jobs(capsys, tree):
    one = run(capsys, "check", tree, "--fps", "5", "--format", "json")
    two = run(capsys, "check", tree, "--fps", "5", "--format", "json", "--jobs", "2")
    assert one == two  # exit code, stdout and stderr, byte for byte
    code, out, err = one
    data = json.loads(out)
    assert code == 2 and err.count("tweenkit: error: ") == len(BAD) == err.count("\n")  # one line per bad file
    assert [Path(f["file"]).relative_to(tree).as_posix() for f in data["files"]] == sorted(GOOD + BAD)
    status = {Path(f["file"]).name: f["status"] for f in data["files"]}
    assert status["broken.gltf"] == status["truncated.glb"] == "error" and status["tank.gltf"] == "failed"
    assert data["summary"] == {**data["summary"], "files": 5, "errors": 2}
    # Text and JUnit are built from the same results.
    assert run(capsys, "check", tree, "--fps", "5", "--jobs", "2") == run(capsys, "check", tree, "--fps", "5")


def test_gimbal_over_a_folder_is_the_same_with_two_jobs(capsys, tree, tmp_path):
    one = run(capsys, "gimbal", tree, "--format", "json", "--plot", tmp_path / "p1")
    two = run(capsys, "gimbal", tree, "--format", "json", "--plot", tmp_path / "p2", "--jobs", "2")
    assert one[:2] == two[:2]
    assert one[2].replace("p1", "p2") == two[2]  # the same errors, then "wrote N plot(s) to DIR"
    code, out, err = one
    data = json.loads(out)
    assert code == 2 and len(data["files"]) == 5
    assert sum(1 for f in data["files"] if "error" in f) == 2
    lines = err.strip().splitlines()
    assert len(lines) == 3 and lines[0].startswith("tweenkit: error: ") and "broken.gltf" in lines[0]
    assert "truncated.glb" in lines[1] and lines[2].startswith("gimbal: wrote ")
    p1, p2 = sorted((tmp_path / "p1").iterdir()), sorted((tmp_path / "p2").iterdir())
    assert [p.name for p in p1] == [p.name for p in p2] and len(p1) == 3  # turret, gimbal, flipper
    assert all(a.read_bytes() == b.read_bytes() for a, b in zip(p1, p2))
    assert run(capsys, "gimbal", tree, "--format", "csv", "--order", "all", "--jobs", "2") == \
        run(capsys, "gimbal", tree, "--format", "csv", "--order", "all")


# progress and --quiet -------------------------------------------------------------------------------


def test_progress_goes_to_a_terminal_only_and_quiet_silences_it(capsys, tree, monkeypatch):
    code, out, err = run(capsys, "check", tree, "--format", "json")
    assert err.count("tweenkit: error: ") == 2 == err.count("\n")  # not a terminal here: no bar, the errors
    monkeypatch.setattr(sys.stderr, "isatty", lambda: True)
    code2, out2, err2 = run(capsys, "check", tree, "--format", "json")
    assert (code2, out2) == (code, out)
    assert "check" in err2 and "check: 5 file(s) in" in err2 and "in this process" in err2
    code3, out3, err3 = run(capsys, "check", tree, "--format", "json", "--quiet")
    assert (code3, out3, err3) == (code, out, err)
    # gimbal: --quiet drops the bar and the notes, never the errors.
    code, _, err = run(capsys, "gimbal", tree, "--quiet", "--plot", tree.parent / "plots")
    assert code == 2 and err.count("tweenkit: error: ") == 2 and "wrote" not in err and "file(s)" not in err


@pytest.mark.parametrize("args,text", [
    (["check", "{tree}", "--jobs", "-1"], "--jobs must be 0 (every CPU) or more"),
    (["gimbal", "{tree}", "--jobs", "2", "--dask-scheduler", "tcp://127.0.0.1:1"], "exclude each other"),
    (["check", "{tree}", "--dask-scheduler", "localhost"], "tcp://HOST:PORT"),
    (["gimbal", "{tree}", "--plot-top", "-1"], "--plot-top must be 0 or more"),
    (["check", "{tree}", "--html", "{tmp}/nowhere/r.html"], "does not exist"),
    (["gimbal", "{tree}", "--html", "{tmp}"], "is a folder"),
    (["compare", str(TANK), str(TANK), "--html", "{tmp}/nowhere/r.html"], "does not exist"),
])
def test_batch_usage_errors_exit_2_with_one_line(capsys, tree, tmp_path, args, text):
    code, out, err = run(capsys, *[a.format(tree=tree, tmp=tmp_path) for a in args])
    assert code == 2 and text in err and out == "" and err.count("\n") == 1


# a real Dask cluster on loopback (the `cluster` fixture is in conftest.py) -------------------


def test_a_dask_cluster_gives_the_same_reports(capsys, tree, cluster, monkeypatch):
    for cmd in (["check", "--fps", "5"], ["gimbal", "--order", "all"]):
        here = run(capsys, *cmd, tree, "--format", "json")
        there = run(capsys, *cmd, tree, "--format", "json", "--dask-scheduler", cluster)
        assert here == there, cmd
    # The workers do not share our working folder: relative inputs are sent as absolute paths.
    monkeypatch.chdir(tree.parent)
    code, out, _ = run(capsys, "gimbal", "assets", "--format", "json", "--dask-scheduler", cluster)
    assert [f["file"] for f in json.loads(out)["files"]] == [str(tree / p) for p in sorted(GOOD + BAD)]
    assert code == 2


# --html in a real browser ------------------------------------------------------------------------------

PROBE = """<script>
window.__errors = [];
window.addEventListener("error", function (e) {
  window.__errors.push(String(e.message || (e.target && (e.target.src || e.target.href)) || "error"));
}, true);
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  document.documentElement.setAttribute("data-probe", JSON.stringify({
    figures: document.querySelectorAll("figure.plot").length,
    images: imgs.length,
    decoded: imgs.filter(function (i) { return i.complete && i.naturalWidth > 0; }).length,
    widths: imgs.map(function (i) { return i.naturalWidth; }),
    rows: document.querySelectorAll("table.channels tbody tr").length,
    links: document.querySelectorAll("table.channels a[href^='#plot-']").length,
    errors: window.__errors,
    title: document.title}));
});
</script>"""


def _chromium(tmp_path, page: Path, *flags) -> subprocess.CompletedProcess:
    require(Path(CHROMIUM).is_file(), f"headless Chromium not found ({CHROMIUM}): the --html tests need it. "
                                      "Install it with `apt-get update && apt-get install -y chromium` (.ci/run "
                                      "does), or set TWEENKIT_CHROMIUM")
    profile = tmp_path / f"chromium-profile-{len(list(tmp_path.glob('chromium-profile-*')))}"
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
           "--disable-background-networking", "--disable-component-update", "--disable-sync",
           "--disable-extensions", "--host-resolver-rules=MAP * ~NOTFOUND", f"--user-data-dir={profile}",
           "--enable-logging=stderr", "--v=0", *flags, page.resolve().as_uri()]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc


def _console_messages(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if ":CONSOLE" in line]


def _check_in_browser(tmp_path, page: Path, plots: int, rows: int):
    """One Chromium run: the page loads without errors (no console message, no failed resource), every
    plot decodes, the expected plots and rows are there, and the screenshot is not blank."""
    import matplotlib.image

    text = page.read_text(encoding="utf-8")
    assert "<script" not in text and "http://" not in text and "https://" not in text
    # The page as written plus a probe that only reads the DOM after "load" (it logs nothing).
    probe = tmp_path / (page.stem + ".probe.html")
    probe.write_text(text.replace("<head>", "<head>" + PROBE, 1), encoding="utf-8")
    shot = tmp_path / (page.stem + ".png")
    proc = _chromium(tmp_path, probe, "--dump-dom", f"--screenshot={shot}", "--window-size=1200,2000",
                     "--hide-scrollbars")
    assert _console_messages(proc.stderr) == []
    found = re.search(r'data-probe="([^"]*)"', proc.stdout)
    assert found, proc.stdout[:500]
    info = json.loads(htmllib.unescape(found.group(1)))
    assert info["errors"] == [] and info["title"].startswith("tweenkit ")
    assert info["figures"] == plots and info["images"] == plots and info["decoded"] == plots
    assert all(w == 768 for w in info["widths"])  # FIGURE_SIZE x FIGURE_DPI
    assert info["rows"] == rows and info["links"] == plots
    img = matplotlib.image.imread(shot)[..., :3]
    assert img.shape[:2] == (2000, 1200)
    assert img.std() > 0.05, "the screenshot is blank"
    coloured = (img.max(axis=2) - img.min(axis=2)) > 0.25
    if plots:
        assert coloured.mean() > 0.001, "no plot is visible in the screenshot"


def test_html_pages_load_in_chromium(capsys, tree, tmp_path):
    # check: 3 plots of the worst rotation channels; the JSON on stdout is the same as without --html.
    page = tmp_path / "check.html"
    plain = run(capsys, "check", tree, "--fps", "5", "--format", "json")
    code, out, err = run(capsys, "check", tree, "--fps", "5", "--format", "json", "--html", page,
                         "--plot-top", "3", "--jobs", "2")
    assert (code, out) == plain[:2] and err == plain[2] + f"check: wrote {page}\n"
    rows = sum(len(f["channels"]) for f in json.loads(out)["files"])
    _check_in_browser(tmp_path, page, 3, rows)
    text = page.read_text()
    assert "broken.gltf" in text and "invalid JSON" in text and "<dt>folder</dt>" in text

    # compare: 2 plots.
    low = tmp_path / "tank5.glb"
    assert run(capsys, "resample", TANK, "-o", low, "--fps", "5")[0] == 0
    page = tmp_path / "compare.html"
    code, out, err = run(capsys, "compare", TANK, low, "--html", page, "--plot-top", "2")
    assert code == 0 and "compare: wrote" in err
    _check_in_browser(tmp_path, page, 2, 6)

    # gimbal: 2 plots, every channel and order in the table.
    page = tmp_path / "gimbal.html"
    code, out, err = run(capsys, "gimbal", tree, "--order", "all", "--format", "json", "--html", page,
                         "--plot-top", "2")
    rows = sum(len(f["channels"]) for f in json.loads(out)["files"])
    assert code == 2 and rows == 8 * 6
    _check_in_browser(tmp_path, page, 2, rows)


def test_html_without_plots_and_atomically(capsys, tree, tmp_path):
    page = tmp_path / "g.html"
    code, _, err = run(capsys, "gimbal", tree, "--html", page, "--plot-top", "0", "--quiet")
    text = page.read_text()
    assert code == 2 and 'class="plot"' not in text and text.count("<tr>") > 8
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == ["g.html"]  # no temporary files


# resample DIR -o OUTDIR ---------------------------------------------------------------------------------


def test_resample_mirrors_a_folder(capsys, tree, tmp_path):
    out = tmp_path / "out"
    code, stdout, err = run(capsys, "resample", tree, "-o", out, "--fps", "10")
    assert code == 2 and stdout == ""
    written = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.gltf"))
    assert written == GOOD
    lines = err.strip().splitlines()
    assert sum(line.startswith("tweenkit: error: ") for line in lines) == 2
    assert f"{tree / 'vehicles/tracked/tank.gltf'} -> {out / 'vehicles/tracked/tank.gltf'}: 1 animation(s), " \
           f"6 channel(s) at 10 fps (--method auto), 42 keys in, 126 keys out" in lines
    assert lines[-1] == f"resample: 3 of 5 file(s) written below {out}, 2 error(s)"
    # --suffix picks the container, --jobs 2 writes the same bytes.
    code, _, err = run(capsys, "resample", tree, "-o", tmp_path / "a", "--fps", "10", "--suffix", ".glb", "--quiet")
    assert code == 2 and err.count("\n") == 2
    code, _, _ = run(capsys, "resample", tree, "-o", tmp_path / "b", "--fps", "10", "--suffix", ".glb", "--jobs", "2")
    a = sorted((tmp_path / "a").rglob("*.glb"))
    assert [p.relative_to(tmp_path / "a").as_posix() for p in a] == [g.replace(".gltf", ".glb") for g in GOOD]
    assert all(p.read_bytes() == (tmp_path / "b" / p.relative_to(tmp_path / "a")).read_bytes() for p in a)
    # Several files and a pattern.
    code, _, err = run(capsys, "resample", SAMPLES / "flip_demo.gltf", str(tree / "vehicles" / "**" / "*.gltf"),
                       "-o", tmp_path / "c", "--suffix", "glb")
    assert code == 0, err
    assert sorted(p.relative_to(tmp_path / "c").as_posix() for p in (tmp_path / "c").rglob("*.glb")) == \
        ["flip_demo.glb", "tracked/tank.glb"]
    # --reduce works per file too.
    code, _, err = run(capsys, "resample", str(SAMPLES / "*_demo.gltf"), "-o", tmp_path / "r", "--reduce",
                       "--max-angle", "0.5")
    assert code == 0 and err.count("reduced to") == 2 and "2 of 2 file(s) written" in err


@pytest.mark.parametrize("args,text", [
    (["resample", "{tree}"], "need -o OUTDIR"),
    (["resample", "{tree}", "-o", "{tmp}/o", "--in-place"], "--in-place takes one file"),
    (["resample", "{tree}", "-o", "{tmp}/o", "--report", "{tmp}/r.json"], "--report takes one file"),
    (["resample", "{tree}", "-o", "{tmp}/o.glb"], "a batch writes into a folder"),
    (["resample", "{tree}", "-o", "{tree}/demos"], "inside the input folder"),
    (["resample", "{tree}", "-o", "{tmp}/o", "--suffix", ".obj"], "--suffix must be one of .glb, .gltf"),
    (["resample", str(TANK), "-o", "{tmp}/x.glb", "--suffix", ".glb"], "--suffix is for a folder"),
    (["resample", "{tree}", "-o", "{tmp}/o", "--max-angle", "1"], "--max-angle applies to --reduce"),
    (["resample", "{tree}", "-o", "{tmp}/o", "--jobs", "2", "--dask-scheduler", "tcp://h:1"], "exclude each other"),
])
def test_resample_batch_usage_errors(capsys, tree, tmp_path, args, text):
    code, out, err = run(capsys, *[a.format(tree=tree, tmp=tmp_path) for a in args])
    assert code == 2 and text in err and out == "" and err.count("\n") == 1
    assert not (tmp_path / "o").exists() and not (tmp_path / "x.glb").exists()
