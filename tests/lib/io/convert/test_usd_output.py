"""convert's USD output: a .usdc streamed through a CrateSink (saved every few values, the
samples already written read back from the file) holds the same layer, value for value, as
the stage built in memory and exported in one go (the way every .usdc was written before)."""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import pytest

from helpers import require_module  # noqa: E402

require_module("pxr")
from helpers import CORPUS  # noqa: E402
from pxr import Gf, Sdf, Vt  # noqa: E402

from gltf_builder import Builder, quats_about_y  # noqa: E402
from tweenkit.errors import OutputError  # noqa: E402
from tweenkit.io.convert import usd_output  # noqa: E402
from tweenkit.io.convert.usd_from_gltf import stage_from_gltf  # noqa: E402
from tweenkit.io.usd.diagnostics import captured  # noqa: E402
from tweenkit.io.usd.stage import pxr_modules  # noqa: E402
from tweenkit.io.usd.write import export_bytes  # noqa: E402
from tweenkit.maths import quat as Q  # noqa: E402
from tweenkit.pipelines.convert import convert  # noqa: E402
from tweenkit.pipelines.inputs import load_checked  # noqa: E402

#: Rotations agree within this angle (they are the very same float32s; the angle says so
#: without depending on the sign or the order of the components).
ROT_TOL_DEG = 1e-9


def _quats(value) -> np.ndarray | None:
    """x, y, z, w rows of a Gf quaternion or a Vt quaternion array, else None."""
    kinds = (Gf.Quatf, Gf.Quath, Gf.Quatd)
    if isinstance(value, kinds):
        value = [value]
    elif not (isinstance(value, (Vt.QuatfArray, Vt.QuathArray, Vt.QuatdArray))):
        return None
    return np.array([[*q.GetImaginary(), q.GetReal()] for q in value], dtype=np.float64).reshape(-1, 4)


def _same_value(a, b) -> bool:
    qa, qb = _quats(a), _quats(b)
    if qa is not None or qb is not None:
        if qa is None or qb is None or qa.shape != qb.shape:
            return False
        return bool(np.degrees(Q.angle(qa, qb)).max(initial=0.0) <= ROT_TOL_DEG)
    return a == b


def layer_contents(path: Path) -> dict:
    """Every spec of the layer at ``path`` (variant specs included): its fields but the time
    samples, and each attribute's time samples as {time: value}."""
    layer = Sdf.Layer.FindOrOpen(str(path))
    specs: dict = {}

    def visit(p):
        spec = layer.GetObjectAtPath(p)
        # A relationship's target paths are visited too; they have no spec object of their own.
        keys = spec.ListInfoKeys() if spec is not None else []
        fields = {k: spec.GetInfo(k) for k in keys if k != "timeSamples"}
        times = layer.ListTimeSamplesForPath(p) if p.IsPropertyPath() else []
        specs[str(p)] = (fields, {t: layer.QueryTimeSample(p, t) for t in times})

    layer.Traverse(Sdf.Path.absoluteRootPath, visit)
    return specs


def assert_same_layers(old: Path, new: Path) -> int:
    """The two layers have the same specs, fields and time samples (times exactly, rotations by
    angle, the rest exactly); returns how many time samples were compared."""
    a, b = layer_contents(old), layer_contents(new)
    assert a.keys() == b.keys()
    compared = 0
    for path in a:
        (fa, sa), (fb, sb) = a[path], b[path]
        assert fa.keys() == fb.keys(), path
        for k in fa:
            assert _same_value(fa[k], fb[k]), (path, k)
        assert list(sa) == list(sb), path          # the same times, exactly, in order
        for t in sa:
            assert _same_value(sa[t], sb[t]), (path, t)
        compared += len(sa)
    return compared


def old_usdc(src: Path, out: Path) -> Path:
    """The .usdc as every convert wrote it before streaming: the stage in memory, exported."""
    scene, _ = load_checked(src)
    pxr = pxr_modules()
    with captured():
        stage, _ = stage_from_gltf(scene)
        out.write_bytes(export_bytes(pxr, stage.GetRootLayer(), out))
    return out


def many_nodes(tmp_path: Path, nodes: int = 30, keys: int = 200) -> Path:
    """``nodes`` nodes in a chain, each with rotation, translation and scale keys, in two
    animations (a variant set) with different key times."""
    b = Builder()
    for i in range(nodes):
        b.node(name=f"n{i}", children=[i + 1] if i + 1 < nodes else [])
    rng = np.random.default_rng(7)
    for a in range(2):
        t = np.sort(rng.uniform(0, 5, keys)).astype(np.float32).astype(np.float64)
        t[0] = 0.0
        inp = b.accessor(t, minmax=True)
        chans = []
        for i in range(nodes):
            chans.append((i, "rotation", inp, b.accessor(quats_about_y(rng.uniform(-170, 170, keys))), "LINEAR"))
            chans.append((i, "translation", inp, b.accessor(rng.normal(size=(keys, 3))), "LINEAR"))
            if i % 3 == 0:
                chans.append((i, "scale", inp, b.accessor(rng.uniform(0.5, 2, (keys, 3))), "LINEAR"))
        b.animation(chans, name=f"take{a}")
    return b.write(tmp_path / "many.glb")


@pytest.fixture
def small_interval(monkeypatch):
    """Save every few hundred values, so that a small file is saved many times over."""
    monkeypatch.setattr(usd_output, "SAVE_EVERY", 500)
    monkeypatch.setattr(usd_output, "VALUES_PER_ATTRIBUTE", 1)
    saves = []
    real = usd_output.CrateSink.save

    def counted(self):
        saves.append(1)
        real(self)

    monkeypatch.setattr(usd_output.CrateSink, "save", counted)
    return saves


def test_a_streamed_usdc_holds_the_values_of_the_exported_one(tmp_path, small_interval):
    src = many_nodes(tmp_path)
    new = tmp_path / "new.usdc"
    convert(src, new)
    assert len(small_interval) > 20          # saved again and again while authoring
    n = assert_same_layers(old_usdc(src, tmp_path / "old.usdc"), new)
    assert n == 2 * 30 * 200 * 2 + 2 * 10 * 200   # every sample of both variants


@pytest.mark.parametrize("name", ["Robot/robot.glb", "RiggedFigure/RiggedFigure.glb",
                                  "AnimatedMorphCube/AnimatedMorphCube.glb",
                                  "AssetGenerator_Animation_NodeMisc/Animation_NodeMisc_07.gltf"])
def test_corpus_usdc_streamed_holds_the_values_of_the_exported_one(tmp_path, small_interval, name):
    """Skeletons (quatf[] per time, variants binding each clip), morph weights, several clips."""
    src = CORPUS / "gltf" / name
    new = tmp_path / "new.usdc"
    convert(src, new)
    assert small_interval
    assert assert_same_layers(old_usdc(src, tmp_path / "old.usdc"), new) > 0


def test_usda_output_is_still_the_in_memory_export(tmp_path):
    src = many_nodes(tmp_path, nodes=3, keys=5)
    convert(src, tmp_path / "a.usda")
    scene, _ = load_checked(src)
    stage, _ = stage_from_gltf(scene)
    assert (tmp_path / "a.usda").read_text() == stage.GetRootLayer().ExportToString()


def test_a_failed_save_midway_leaves_no_file_and_no_temporary_folder(tmp_path, monkeypatch, small_interval):
    """A save that fails after several succeeded (a full temporary disk): one OutputError
    naming the target, nothing lands, and the private folder is gone."""
    real = usd_output.CrateSink.save   # small_interval's counting save

    def failing(self):
        if len(small_interval) == 3:
            raise self._failed(None)
        real(self)

    monkeypatch.setattr(usd_output.CrateSink, "save", failing)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    out = tmp_path / "out" / "m.usdc"
    with pytest.raises(OutputError, match=r"^" + str(out) + ": cannot write: USD could not save the layer"):
        convert(many_nodes(tmp_path, nodes=5, keys=200), out)
    assert len(small_interval) == 3
    assert not out.exists() and not out.parent.exists()
    assert list(tmp.iterdir()) == []
