"""--quiet in every command: only errors reach stderr; the exit code is the same."""
from __future__ import annotations

import pytest
from helpers import rotation_file, run_cli


def _strided(tmp_path):
    """A file with byteStride on its animation accessors: every writing command repairs it and
    says so in a note."""
    def edit(doc):
        for acc in doc["accessors"]:
            doc["bufferViews"][acc["bufferView"]]["byteStride"] = {"SCALAR": 4, "VEC4": 16}[acc["type"]]
    return rotation_file(tmp_path, "s.gltf", times=(0.0, 0.5, 1.0, 1.5), edit=edit)


@pytest.mark.parametrize("command", ["inspect", "check", "gimbal", "compare", "resample", "resample --reduce",
                                     "reduce", "convert", "rules"])
def test_quiet_leaves_only_errors_on_stderr(capsys, tmp_path, command):
    src = _strided(tmp_path)
    name, *extra = command.split()
    args = {"inspect": [src], "check": [src], "gimbal": [src], "compare": [src, src], "rules": [],
            "resample": [src, "-o", tmp_path / "o.glb", *extra], "reduce": [src, "-o", tmp_path / "r.glb"],
            "convert": [src, tmp_path / "c.usda"]}[name]
    code, out, err = run_cli(capsys, name, *args)
    assert code in (0, 1) and "Traceback" not in err
    if name in ("resample", "reduce", "convert"):
        assert "note: repaired 2 animation accessors with byteStride" in err
    quiet_code, quiet_out, quiet_err = run_cli(capsys, name, *args, "--quiet")
    # --quiet silences notes and progress, never the reason of a failure (its last line)
    reason = err.splitlines()[-1] + "\n" if code else ""
    assert reason.startswith(f"tweenkit {name}: ") or not code
    assert (quiet_code, quiet_out, quiet_err) == (code, out, reason)
    bad = tmp_path / "bad.gltf"
    bad.write_text("{")
    if name in ("inspect", "check", "gimbal"):  # errors still reach stderr
        code, _, err = run_cli(capsys, name, bad, "--quiet")
        assert code == 2 and err.startswith("tweenkit: error: ") and err.count("\n") == 1


def test_q_is_the_short_form_of_quiet(capsys, tmp_path):
    src = _strided(tmp_path)
    args = [src, "-o", tmp_path / "o.glb"]
    assert run_cli(capsys, "resample", *args, "-q") == run_cli(capsys, "resample", *args, "--quiet")
    assert run_cli(capsys, "resample", *args, "-q")[2] == ""
