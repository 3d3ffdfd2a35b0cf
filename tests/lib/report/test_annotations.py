"""tweenkit.report.annotations: check results as CI annotations (level, file, line, title, message)."""
from __future__ import annotations

import json
from pathlib import Path

from helpers import rotation_file
from tweenkit.pipelines.check import FileResult, check_file
from tweenkit.report.annotations import UNREADABLE, Annotation, annotations
from tweenkit.rules import Finding


def test_a_bad_gltf_gets_the_line_of_its_pointer(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    bad = rotation_file(tmp_path, "bad.gltf", times=(0.0, 0.5, 0.4))
    bad.write_text(json.dumps(json.loads(bad.read_text()), indent=4))
    first, note = annotations([check_file(Path("bad.gltf"))], tmp_path)
    assert first.level == "error" and first.title == "ACCESSOR_ANIMATION_INPUT_NON_INCREASING"
    assert first.file == "bad.gltf" and "is not after key 1" in first.message
    assert bad.read_text().splitlines()[first.line - 1].strip() == '"input": 0,'
    assert note.level == "notice" and note.title == "TWEENKIT_NOT_MEASURED"
    assert bad.read_text().splitlines()[note.line - 1].strip() == "{"      # /accessors/0


def test_glb_usd_unreadable_and_outside_files(tmp_path):
    base = tmp_path / "repo"
    (base / "art").mkdir(parents=True)
    glb = base / "art" / "bad.glb"
    glb.write_bytes(b"glTF")
    results = [FileResult(str(glb), "failed", findings=[Finding("X", "warning", "w", pointer="/accessors/1")]),
               FileResult(str(tmp_path / "out.usda"), "error", "out.usda: cannot open",
                          [Finding("Y", "info", "i", pointer="/Root")])]
    assert annotations(results, base) == [
        Annotation("warning", "art/bad.glb", None, "X", "w"),
        Annotation("error", str(tmp_path / "out.usda"), None, UNREADABLE, "out.usda: cannot open"),
        Annotation("notice", str(tmp_path / "out.usda"), None, "Y", "i")]
