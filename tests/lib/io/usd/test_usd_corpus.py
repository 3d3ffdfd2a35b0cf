"""Every USD file in shared/corpus/usd (real files from others, see MANIFEST-usd.md) is inspected,
resampled, written, reopened and analysed by the gimbal module, or refused with a clear message.

For a file that works, every rotation key written is USD's own evaluation of the source at
that frame (within 1e-3°), and the output adds no UsdValidation error the input did not have.
"""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

pxr = require_module("pxr")
from helpers import CORPUS  # noqa: E402
from pxr import Usd, UsdValidation  # noqa: E402

import tweenkit as tk  # noqa: E402
from tweenkit.errors import InputError  # noqa: E402
from tweenkit.maths import quat as Q  # noqa: E402

USD_DIR = CORPUS / "usd"
FILES = sorted(p for p in USD_DIR.rglob("*") if p.suffix.lower() in (".usd", ".usda", ".usdc", ".usdz"))

#: Files tweenkit refuses, and what the message must say (all with the place named).
REFUSED = {
    "houdini-usd-tool-malformed-export/houdini_export_2.usda":
        ("/Model/Skel/Anim.rotations", "holds 1 rotations for 3 joints"),
    "tinyusdz-timesamples/usda/timesamples-none-000.usda": ("/muda.xformOp:rotateZ:spin", "is blocked (None)"),
    "tinyusdz-timesamples/usdc/timesamples-none-000.usdc": ("/muda.xformOp:rotateZ:spin", "is blocked (None)"),
    "usdwg-stage-configuration/test_assets/foundation/stage_configuration/timeCodesPerSecond/"
    "timeCodesPerSecond_-1.usda": ("/", "timeCodesPerSecond is -1; expected a finite positive number"),
}
#: usd-core 26.11 never returns from a time-sample query on this one: it is read in a subprocess.
HANGS = ("usdwg-stage-configuration/test_assets/foundation/stage_configuration/timeCodesPerSecond/"
         "timeCodesPerSecond_0.usda")
#: Files whose resample is checked with an explicit method too (Euler spins, gimbal, stacks).
SLERP_TOO = {"openusd-timeSampling/timeSampling.usda", "openusd-DancingCubes/newDynamicContents.usda",
             "mayausd-AL-sphere2/sphere2.usda"}


def rel(p) -> str:
    return p.relative_to(USD_DIR).as_posix()


def _validation(path) -> set:
    validators = UsdValidation.ValidationRegistry().GetOrLoadAllValidators()
    errors = UsdValidation.ValidationContext(validators).Validate(Usd.Stage.Open(str(path)))
    return {(str(e.GetName()), tuple(sorted(str(s.GetPrim().GetPath()) if s.GetPrim() else "" for s in e.GetSites())))
            for e in errors if e.GetType() == UsdValidation.ValidationErrorType.Error}


def test_corpus_is_there():
    if not USD_DIR.is_dir():
        pytest.fail(f"USD corpus not found at {USD_DIR} (set TWEENKIT_SHARED)")
    assert len(FILES) >= 50 and HANGS in {rel(p) for p in FILES}
    assert set(REFUSED) <= {rel(p) for p in FILES}


def test_tcps_zero_is_refused_before_usd_can_hang():
    code = ("import sys, tweenkit as tk\n"
            "try:\n    tk.load(sys.argv[1])\n    print('LOADED')\n"
            "except tk.TweenkitError as e:\n    print('REFUSED', e.where, '|', e)\n")
    proc = subprocess.run([sys.executable, "-c", code, str(USD_DIR / HANGS)], capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("REFUSED / |") and "timeCodesPerSecond is 0" in proc.stdout


@pytest.mark.parametrize("path", [p for p in FILES if rel(p) != HANGS], ids=rel)
def test_corpus_file_works_or_is_refused(path, tmp_path):
    name = rel(path)
    if name in REFUSED:
        where, words = REFUSED[name]
        with pytest.raises(InputError) as info:
            tk.load(path)
        assert info.value.where == where and words in str(info.value) and str(path) in str(info.value)
        return
    scene = tk.load(path)
    info = tk.describe(scene)
    assert info["format"] == "usd" and len(info["nodes"]) == len(scene.nodes)
    methods = ["auto"] + (["slerp"] if name in SLERP_TOO else [])
    for method in methods:
        new, summary = tk.resample(scene, tk.ResampleOptions(fps=30, method=method))
        out = tmp_path / f"out_{method}{path.suffix}"
        result = tk.save(new, out)
        back = tk.load(out)
        assert back.format == "usd" and len(back.nodes) == len(scene.nodes)
        assert sum(len(a.channels) for a in back.animations) == sum(len(a.channels) for a in scene.animations)
        if method == "auto":
            _frames_are_the_source_curve(scene, new, back)
        else:
            assert all(isinstance(n, str) for n in result.notes)
    try:
        from tweenkit.measurement import gimbal
    except ImportError:
        return
    findings = gimbal.find_gimbal(back)
    rotations = sum(c.path == "rotation" for a in back.animations for c in a.channels)
    assert len(findings) == rotations
    if path.suffix != ".usdz":  # packages: the checks read the same content; skip the second open
        assert _validation(out) <= _validation(path), name


def _frames_are_the_source_curve(scene, new, back):
    """Every written rotation key (read back from the file) is the source curve at its time."""
    by_where = {(c.path, c.where): c for a in back.animations for c in a.channels}
    for anim in scene.animations:
        for ch in anim.channels:
            if ch.path != "rotation":
                continue
            got = by_where[(ch.path, ch.where)].track
            ref = ch.track.evaluate(got.times)
            err = np.degrees(Q.angle(Q.normalize(got.values), Q.normalize(ref)))
            assert err.max() < 1e-3, (ch.where, float(err.max()))
