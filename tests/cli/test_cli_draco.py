"""Every command on files with KHR_draco_mesh_compression: the corpus's Draco files go
through with exit 0 or 1; without DracoPy a command says so in ONE note line; corrupt
Draco bytes are one error line and exit 2 where a measure needs the vertices."""
from __future__ import annotations

import sys

import pytest
from draco_files import draco_box, draco_views, with_view_bytes
from helpers import CORPUS, require, run_cli, require_module

from tweenkit import extras

DRACO = sorted((CORPUS / "gltf-compressed").glob("*.draco.glb"))
POINTER = "/meshes/0/primitives/0/extensions/KHR_draco_mesh_compression"
NOTE = "Draco mesh"


@pytest.fixture(autouse=True)
def dracopy():
    require(extras.available("draco"), "DracoPy is missing (pip install -e '.[test]' installs it)")


def _notes(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("note:") and NOTE in line]


@pytest.mark.parametrize("src", DRACO, ids=lambda p: p.name)
def test_every_command_reads_the_corpus_draco_files(capsys, tmp_path, src):
    out = tmp_path / "out.glb"
    runs = [("inspect", src), ("check", src), ("gimbal", src), ("resample", src, "-o", out),
            ("compare", src, out), ("reduce", src, "-o", tmp_path / "reduced.glb")]
    for args in runs:
        code, _, err = run_cli(capsys, *args)
        assert code in (0, 1), (args[0], err)
        assert "tweenkit: error" not in err and not _notes(err), (args[0], err)
    assert draco_views(out) == draco_views(src) == draco_views(tmp_path / "reduced.glb")


def test_without_dracopy_compare_gives_one_note(capsys, tmp_path, monkeypatch):
    src = draco_box(tmp_path / "box.glb")
    assert run_cli(capsys, "resample", src, "-o", tmp_path / "out.glb")[0] == 0
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    code, out, err = run_cli(capsys, "compare", src, tmp_path / "out.glb")
    assert code == 0 and out
    assert _notes(err) == ["note: 1 Draco mesh measured from its POSITION min/max, not its vertices "
                           "(pip install 'tweenkit[draco]' decodes it)"]
    assert not _notes(run_cli(capsys, "compare", src, tmp_path / "out.glb", "--quiet")[2])


def test_without_dracopy_check_adds_the_files_up_in_one_note(capsys, tmp_path, monkeypatch):
    files = [draco_box(tmp_path / f"box{i}.glb") for i in range(3)]
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    code, _, err = run_cli(capsys, "check", *files, "--fps", "30")
    assert code == 0
    assert _notes(err) == ["note: 3 Draco meshes in 3 files measured from their POSITION min/max, not their "
                           "vertices (pip install 'tweenkit[draco]' decodes them)"]
    assert not _notes(run_cli(capsys, "check", *files, "--fps", "30", "--quiet")[2])


def test_without_dracopy_resample_report_and_reduce_note_it(capsys, tmp_path, monkeypatch):
    src = draco_box(tmp_path / "box.glb")
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "a.glb", "--report", tmp_path / "a.json")
    assert code == 0 and len(_notes(err)) == 1
    code, _, err = run_cli(capsys, "reduce", src, "-o", tmp_path / "b.glb", "--max-distance", "0.001")
    assert code == 0 and len(_notes(err)) == 1
    code, _, err = run_cli(capsys, "resample", src, "-o", tmp_path / "c.glb")  # measures nothing
    assert code == 0 and not _notes(err)


@pytest.mark.parametrize("args", [("compare", "{bad}", "{bad}"), ("resample", "{bad}", "-o", "{tmp}/x.glb",
                                                                  "--report", "{tmp}/x.json")])
def test_corrupt_draco_bytes_are_one_error_line(capsys, tmp_path, args):
    bad = with_view_bytes(draco_box(tmp_path / "box.glb"), tmp_path / "bad.glb")
    before = bad.read_bytes()
    code, out, err = run_cli(capsys, *[a.format(bad=bad, tmp=tmp_path) for a in args])
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "Traceback" not in err
    assert f"{bad}: {POINTER}: Draco cannot decode bufferView 0" in err
    assert bad.read_bytes() == before and not list(tmp_path.glob("x.*"))


def test_check_reports_corrupt_draco_bytes_as_an_error(capsys, tmp_path):
    good = draco_box(tmp_path / "box.glb")
    bad = with_view_bytes(good, tmp_path / "bad.glb")
    code, out, _ = run_cli(capsys, "check", good, bad, "--fps", "30")
    assert code == 2 and f"{POINTER}: Draco cannot decode" in out


def test_resample_without_a_measure_passes_corrupt_draco_bytes_through(capsys, tmp_path):
    bad = with_view_bytes(draco_box(tmp_path / "box.glb"), tmp_path / "bad.glb")
    code, _, _ = run_cli(capsys, "resample", bad, "-o", tmp_path / "out.glb")
    assert code == 0 and draco_views(tmp_path / "out.glb") == draco_views(bad)


def test_convert_without_dracopy_is_one_error_line(capsys, tmp_path, monkeypatch):
    require_module("pxr")
    src = draco_box(tmp_path / "box.glb")
    monkeypatch.setitem(sys.modules, "DracoPy", None)
    code, out, err = run_cli(capsys, "convert", src, tmp_path / "x.usda")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert err.strip() == (f"tweenkit: error: {src}: {POINTER}: a Draco-compressed mesh; converting it needs "
                           "DracoPy: pip install 'tweenkit[draco]'")
    assert not list(tmp_path.glob("x.*"))
