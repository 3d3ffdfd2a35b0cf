"""The committed samples are what samples/make_samples.py makes, and they are valid."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np

import tweenkit as tk
from helpers import run_validator
from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
ASSETS = ("tank", "gimbal_demo", "flip_demo")


def test_samples_regenerate_byte_identical(tmp_path):
    subprocess.run([sys.executable, str(SAMPLES / "make_samples.py"), "--out", str(tmp_path)],
                   check=True, capture_output=True, timeout=120)
    for name in ASSETS:
        for suffix in (".gltf", ".bin"):
            assert (tmp_path / (name + suffix)).read_bytes() == (SAMPLES / (name + suffix)).read_bytes(), name


def test_samples_are_valid_and_as_described():
    files = [SAMPLES / f"{n}.gltf" for n in ASSETS]
    reports = run_validator(files)
    for f in files:
        assert reports[str(f)]["numErrors"] == 0 and reports[str(f)]["numWarnings"] == 0
    tank = tk.load(SAMPLES / "tank.gltf")
    names = [n.name for n in tank.nodes]
    assert names == ["tank", "hull", "wheel_FL", "wheel_FR", "wheel_RL", "wheel_RR", "turret", "barrel"]
    assert tank.nodes[7].parent == 6 and tank.nodes[6].parent == 1 and tank.nodes[1].parent == 0
    turret = next(c for c in tank.animations[0].channels if c.node == 6)
    times = turret.track.times
    assert times.tolist() == [0.0, 0.5, 2.0]            # three keys, not equidistant
    gimbal = tk.load(SAMPLES / "gimbal_demo.gltf").animations[0].channels[0].track
    pitch = np.degrees(E.decompose(gimbal.values, "XYZ").angles[:, 1])
    assert pitch.min() < -95 and pitch.max() > 95      # the sweep crosses both locks, continuously
    flips = tk.load(SAMPLES / "flip_demo.gltf").animations[0].channels[0].track.values
    assert np.all(np.sum(flips[1:] * flips[:-1], axis=1) < 0)
    # Resampled, the flip demo is the smooth 0 -> 140 degree yaw it encodes, not a long-way spin.
    new, _ = tk.resample(tk.load(SAMPLES / "flip_demo.gltf"), tk.ResampleOptions(fps=60))
    q = new.animations[0].channels[0].track.values
    yaw = np.degrees(Q.angle(q[:1], q))
    assert np.all(np.diff(yaw) >= -1e-6) and abs(yaw[-1] - 140) < 1e-3
