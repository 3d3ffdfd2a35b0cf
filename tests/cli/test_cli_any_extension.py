"""A glTF named on the command line is read whatever its extension (VRM Animation's
``.vrma``, a GLB; or a JSON glTF under any name): every command takes it, known by its
content; outputs keep the extension rules."""
from __future__ import annotations

import shutil

import pytest

import tweenkit as tk
from helpers import rotation_file, run_cli, run_validator
from tweenkit.errors import UsageError
from tweenkit.io import input_format


@pytest.fixture
def vrma(tmp_path):
    """``walk.vrma``: a GLB under VRM Animation's extension; ``walk.anim``: a JSON glTF (+ .bin)."""
    shutil.copy(rotation_file(tmp_path, "src.glb"), tmp_path / "walk.vrma")
    rotation_file(tmp_path, "walk.gltf").rename(tmp_path / "walk.anim")
    return tmp_path / "walk.vrma"


def test_input_format_sniffs_the_content(vrma, tmp_path):
    assert input_format(vrma) == "gltf" and input_format(tmp_path / "walk.anim") == "gltf"
    (tmp_path / "notes.txt").write_text("hello")
    with pytest.raises(UsageError, match="not a glTF by its content"):
        input_format(tmp_path / "notes.txt")
    assert tk.load(vrma).animations[0].channels[0].track.keys == 3


@pytest.mark.external
def test_every_command_takes_it(capsys, vrma, tmp_path):
    before = vrma.read_bytes()
    outs = []
    for args in (("inspect", vrma), ("check", vrma), ("gimbal", vrma), ("compare", vrma, tmp_path / "walk.anim"),
                 ("inspect", tmp_path / "walk.anim"),
                 ("resample", vrma, "--fps", "10", "-o", tmp_path / "r.glb"),
                 ("reduce", vrma, "-o", tmp_path / "d.glb"),
                 ("convert", vrma, tmp_path / "c.usda")):
        code, _, err = run_cli(capsys, *args)
        assert code in (0, 1) and "tweenkit: error" not in err, (args, err)
        outs += [a for a in args[1:] if str(a).endswith(".glb")]
    report = run_validator(outs)
    assert all(report[str(o)]["numErrors"] == 0 for o in outs), report
    assert vrma.read_bytes() == before
    # outputs are named by their format: .vrma as an output is a usage error, nothing written
    code, _, err = run_cli(capsys, "resample", vrma, "--fps", "10", "-o", tmp_path / "x.vrma")
    assert code == 2 and "unknown output type '.vrma'" in err and not (tmp_path / "x.vrma").exists()
