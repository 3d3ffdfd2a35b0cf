"""Duplicate key times (Blender writes a jump as two keys at one time): read as players read
them (the later key holds from that time on), described by inspect, reported by check,
refused by the operations without --force and repaired with it into a valid file."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import tweenkit as tk
from gltf_builder import Builder, quats_about_y
from helpers import run_cli, run_validator
from tweenkit.errors import InputError
from tweenkit.operations.repair import untie
from tweenkit.pipelines.inputs import load_checked

F32_STEP_BELOW = float(np.nextafter(np.float32(0.5), np.float32(-1)))


def blender_jump(tmp_path: Path, name: str = "jump.gltf") -> Path:
    """arm: a rotation that jumps twice (0.5 s: 30° -> 60°; 1 s: 90° -> 10° -> 20°, a run of
    three); leg: a translation whose first two keys share 0 s."""
    b = Builder()
    b.node(name="arm")
    b.node(name="leg")
    t = b.accessor(np.array([0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.5]), minmax=True)
    o = b.accessor(quats_about_y([0, 30, 60, 90, 10, 20, 45]))
    t2 = b.accessor(np.array([0, 0, 1.0]), minmax=True)
    o2 = b.accessor(np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]]))
    b.animation([(0, "rotation", t, o, "LINEAR"), (1, "translation", t2, o2, "LINEAR")], name="jump")
    return b.write(Path(tmp_path) / name)


def test_untie_keeps_the_jump_right_continuous():
    t = np.array([0, 0.5, 0.5, 1.0, 1.0, 1.0, 1.5])
    new, keep, jumps = untie(t)
    assert jumps == 2
    assert keep.tolist() == [True, True, True, True, False, True, True]  # the middle of a run: never shown
    assert new.tolist() == [0, F32_STEP_BELOW, 0.5, float(np.nextafter(np.float32(1), np.float32(0))), 1.0, 1.5]
    assert np.all(np.diff(new) > 0)
    # a run at 0 s cannot move below 0: the earlier key goes
    new, keep, jumps = untie(np.array([0.0, 0.0, 1.0]))
    assert new.tolist() == [0.0, 1.0] and keep.tolist() == [False, True, True] and jumps == 1
    # the step below would land on the key before: the earlier key goes
    a = float(np.nextafter(np.float32(0.5), np.float32(-1)))
    new, keep, _ = untie(np.array([a, 0.5, 0.5]))
    assert new.tolist() == [a, 0.5] and keep.tolist() == [True, False, True]
    assert untie(np.array([0.0, 1.0]))[1] is None


def test_the_reader_reads_the_curve_players_show(tmp_path):
    scene = tk.load(blender_jump(tmp_path))
    arm, leg = scene.animations[0].channels
    assert arm.track.meta["ties"] == 2 and leg.track.meta["ties"] == 1
    q = arm.track.values
    deg = np.degrees(2 * np.arctan2(q[:, 1], q[:, 3]))
    assert np.allclose(deg, [0, 30, 60, 90, 20, 45], atol=1e-4)  # 10° (the middle of the run) is never shown
    assert leg.track.times.tolist() == [0.0, 1.0] and leg.track.values[:, 0].tolist() == [1.0, 2.0]


def test_decreasing_times_stay_refused(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0, 0.5], minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 1, 2])), "LINEAR")])
    p = b.write(tmp_path / "d.gltf")
    for force in (False, True):
        with pytest.raises(InputError, match="increase strictly"):
            load_checked(p, force=force)


def test_inspect_describes_check_reports_operations_need_force(capsys, tmp_path):
    p = blender_jump(tmp_path)
    before = p.read_bytes()
    code, out, err = run_cli(capsys, "inspect", p, "--format", "json")
    assert code == 0 and err == "" and '"keys": 6' in out
    code, out, _ = run_cli(capsys, "check", p)
    assert code == 1 and "ACCESSOR_ANIMATION_INPUT_NON_INCREASING" in out
    for args in (("resample", "--fps", "10", "-o", tmp_path / "x.glb"), ("reduce", "-o", tmp_path / "x.glb"),
                 ("gimbal",), ("convert", tmp_path / "x.usda"), ("compare", p)):
        code, out, err = run_cli(capsys, *args[:1], p, *args[1:])
        assert code == 2 and err.count("\n") == 1 and "--force repairs it" in err, (args, err)
        assert not list(tmp_path.glob("x.*"))
    assert p.read_bytes() == before


@pytest.mark.external
def test_force_repairs_into_a_valid_file_with_one_note(capsys, tmp_path):
    p = blender_jump(tmp_path)
    outs = []
    note = "note: repaired 3 duplicate key times in 2 channel(s) (the later key holds from that time on)"
    for cmd, extra in (("resample", ("--fps", "10")), ("reduce", ())):
        out = tmp_path / f"{cmd}.glb"
        code, _, err = run_cli(capsys, cmd, p, "-o", out, "--force", *extra)
        assert code == 0, err
        assert [line for line in err.splitlines() if "duplicate key times" in line] == [note]
        outs.append(out)
    code, _, err = run_cli(capsys, "convert", p, tmp_path / "c.usda", "--force")
    assert code == 0 and [line for line in err.splitlines() if "duplicate key times" in line] == [note], err
    code, _, err = run_cli(capsys, "convert", tmp_path / "c.usda", tmp_path / "convert.glb")
    assert code == 0, err
    outs.append(tmp_path / "convert.glb")
    for cmd in (("gimbal", p, "--force"), ("compare", p, p, "--force")):
        code, _, err = run_cli(capsys, *cmd)
        assert code in (0, 1) and "duplicate key times" in err, err
    report = run_validator(outs)
    for out in outs:
        assert report[str(out)]["numErrors"] == 0, report[str(out)]
    # the repaired curve: just before 0.5 s the arm is at 30°, from 0.5 s on at 60°
    arm = tk.load(outs[2]).animations[0].channels[0].track
    i = int(np.searchsorted(arm.times, 0.5))
    assert arm.times[i] == 0.5 and arm.times[i - 1] == F32_STEP_BELOW
