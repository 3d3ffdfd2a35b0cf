"""Error metrics against independent computations (scipy as the oracle)."""
from __future__ import annotations

import numpy as np
import pytest
from gltf_builder import Builder, quats_about_y
from helpers import CORPUS
from scipy.spatial.transform import Rotation, Slerp

import tweenkit as tk
from tweenkit.maths import quat as Q
from tweenkit.measurement.metrics import ShellMetric, measure
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation, Channel, Node, Scene


def _scene(tracks: dict, parents=None, name="s") -> Scene:
    """A bare scene: nodes 0..n-1 (node i's parent from ``parents``), one animation of ``tracks``."""
    n = 1 + max(k[0] for k in tracks)
    parents = parents or {}
    nodes = [Node(index=i, name=f"n{i}", parent=parents.get(i), translation=np.array([0.0, 1.0, 0.0]) * (i > 0))
             for i in range(n)]
    for c, p in parents.items():
        nodes[p].children.append(c)
    anim = Animation("a", 0, [Channel(node=k[0], path=k[1], track=t) for k, t in tracks.items()])
    return Scene(path=name, format="test", nodes=nodes, animations=[anim])


def _random_rotation_track(rng, keys=12, duration=2.0):
    """A random walk of rotations, at most ~70 degrees between keys, at non-uniform times."""
    t = np.sort(rng.uniform(0, duration, keys))
    t[0], t[-1] = 0.0, duration
    steps = Rotation.from_rotvec(rng.normal(size=(keys, 3)) * 0.5)
    q = [Rotation.identity()]
    for s in steps[1:]:
        q.append(s * q[-1])
    return Track(t, Q.unflip(Rotation.concatenate(q).as_quat()), "LINEAR", True)


@pytest.mark.parametrize("seed", range(5))
def test_max_angle_agrees_with_scipy_slerp(seed):
    rng = np.random.default_rng(seed)
    src = _random_rotation_track(rng)
    t_out = np.linspace(0, 2.0, 9)
    out = Track(t_out, src.evaluate(t_out), "LINEAR", True)
    report = measure(_scene({(0, "rotation"): src}), _scene({(0, "rotation"): out}), shell_distance=1.0)
    (ch,) = report.channels
    # Independent dense computation: scipy's Slerp on both curves at 20 kHz.
    dense = np.linspace(0, 2.0, 40001)
    a = Slerp(src.times, Rotation.from_quat(src.values))(dense)
    b = Slerp(out.times, Rotation.from_quat(out.values))(dense)
    oracle = np.degrees((a.inv() * b).magnitude()).max()
    assert ch.max_angle_deg == pytest.approx(oracle, rel=0.01)
    assert ch.mean_angle_deg <= ch.rms_angle_deg <= ch.max_angle_deg


@pytest.mark.parametrize("d", [0.25, 1.0, 3.0])
def test_single_root_shell_distance_bounds(d):
    rng = np.random.default_rng(7)
    src = _random_rotation_track(rng)
    t_out = np.linspace(0, 2.0, 5)
    out = Track(t_out, src.evaluate(t_out), "LINEAR", True)
    ref, cand = _scene({(0, "rotation"): src}), _scene({(0, "rotation"): out})
    report = measure(ref, cand, shell_distance=d)
    (ch,) = report.channels
    theta = np.radians(ch.max_angle_deg)
    chord = 2 * d * np.sin(theta / 2)
    assert chord * np.sqrt(2 / 3) * (1 - 1e-9) <= ch.max_distance <= chord * (1 + 1e-9)
    assert report.summary["shell_distance"] == d


def test_parent_error_moves_child_vertices():
    rng = np.random.default_rng(3)
    parent = _random_rotation_track(rng)
    t_out = np.linspace(0, 2.0, 4)
    coarse = Track(t_out, parent.evaluate(t_out), "LINEAR", True)
    child_rot = Track([0.0, 2.0], quats_about_y([0, 30]), "LINEAR", True)
    ref = _scene({(0, "rotation"): parent, (1, "rotation"): child_rot}, parents={1: 0})
    cand = _scene({(0, "rotation"): coarse, (1, "rotation"): child_rot}, parents={1: 0})
    report = measure(ref, cand, shell_distance=0.5)
    by = {(c.node_index, c.path): c for c in report.channels}
    assert by[(1, "rotation")].max_angle_deg < 1e-9          # the child's own curve is exact...
    assert by[(1, "rotation")].max_distance > by[(0, "rotation")].max_distance  # ...its vertices, 1 unit out, move more
    assert by[(0, "rotation")].max_distance > 0


def test_shell_metric_is_swappable():
    class Origin(ShellMetric):
        name = "origin"
        stacked = False   # called per node, with (T, 4, 4) matrices

        def __call__(self, w_ref, w_cand, d):
            return np.linalg.norm(w_ref[:, :3, 3] - w_cand[:, :3, 3], axis=1)

    rng = np.random.default_rng(1)
    src = _random_rotation_track(rng)
    out = Track([0.0, 2.0], src.evaluate([0.0, 2.0]), "LINEAR", True)
    report = measure(_scene({(0, "rotation"): src}), _scene({(0, "rotation"): out}), metric=Origin())
    assert report.summary["metric"] == "origin"
    assert report.channels[0].max_distance == 0.0  # a root rotation never moves its origin


@pytest.mark.parametrize("lead", [(7,), (3, 5)])
def test_shell_metric_is_the_largest_virtual_vertex_distance(lead):
    rng = np.random.default_rng(len(lead))
    w_ref, w_cand = (rng.normal(size=lead + (4, 4)) for _ in range(2))
    d = rng.uniform(0.1, 3.0, lead[:-1]) if len(lead) > 1 else 1.7
    got = ShellMetric()(w_ref, w_cand, d)
    dd = np.broadcast_to(np.asarray(d)[..., None] if len(lead) > 1 else d, lead)
    want = np.zeros(lead)
    for axis in range(3):   # the vertex d e_axis, carried by each transform
        v = np.zeros(lead + (4,))
        v[..., axis] = dd
        v[..., 3] = 1.0
        gap = np.einsum("...ij,...j->...i", w_ref - w_cand, v)[..., :3]
        want = np.maximum(want, np.linalg.norm(gap, axis=-1))
    assert got.shape == lead and np.allclose(got, want, rtol=1e-12, atol=0)


def test_shell_metric_on_planes_equals_the_matrix_form():
    rng = np.random.default_rng(3)
    w_ref, w_cand = (rng.normal(size=(5, 9, 4, 4)) for _ in range(2))
    d = rng.uniform(0.1, 3.0, 5)
    want = ShellMetric()(w_ref, w_cand, d)
    planes = [np.ascontiguousarray(np.moveaxis(w[..., :3, :], (-2, -1), (0, 1))) for w in (w_ref, w_cand)]
    got = ShellMetric().planes(*planes, d)
    assert got.shape == (5, 9) and np.allclose(got, want, rtol=1e-12, atol=0)


def test_a_metric_redefined_on_matrices_is_not_called_on_planes():
    class Origin(ShellMetric):
        def __call__(self, w_ref, w_cand, d):
            return np.linalg.norm(w_ref[..., :3, 3] - w_cand[..., :3, 3], axis=-1)

    assert Origin.planes is None and ShellMetric.planes is not None


@pytest.mark.parametrize("name", ["RiggedSimple/RiggedSimple.gltf", "Robot/robot.glb"])
def test_skinned_vertex_error(name):
    src = tk.load(CORPUS / "gltf" / name)
    same = measure(src, src)
    assert same.skins and all(s.max_vertex_error < 1e-9 for s in same.skins)
    new, _ = tk.resample(src, tk.ResampleOptions(fps=8, method="lerp"))
    report = measure(src, new)
    assert report.skins and report.summary["max_vertex_error"] > 1e-4
    # A skinned vertex error cannot exceed what its joints' shells suggest by orders of magnitude.
    assert report.summary["max_vertex_error"] < 100 * max(c.max_distance for c in report.channels)


def test_default_shell_distance_from_meshes():
    tank = tk.load(tk.__file__.replace("lib/tweenkit/__init__.py", "samples/tank.gltf"))
    from tweenkit.measurement.metrics import default_shell_distances

    d = default_shell_distances(tank)
    barrel = tank.document.mesh_positions(tank.nodes[7].mesh)
    assert d[7] == pytest.approx(np.linalg.norm(barrel, axis=1).max())
    assert d[6] > d[7]            # the turret carries the barrel
    assert d[0] >= d[1] > 0       # the root bounds the whole tank


def test_identical_files_report_zero(tmp_path):
    b = Builder()
    b.node(name="n")
    t = b.accessor([0.0, 1.0, 2.0], minmax=True)
    b.animation([(0, "rotation", t, b.accessor(quats_about_y([0, 60, 170])), "LINEAR")])
    path = b.write(tmp_path / "a.glb")
    report = measure(tk.load(path), tk.load(path))
    assert report.summary["max_angle_deg"] == 0.0 and report.summary["max_distance"] == 0.0


def test_chunking_does_not_change_the_figures(monkeypatch):
    """The (nodes x samples) budget splits time into chunks; maxima and their times stay the
    same, and means and RMS only move by summation order."""
    import tweenkit.measurement.metrics as M

    src = tk.load(CORPUS / "gltf" / "RiggedFigure" / "RiggedFigure.glb")
    new, _ = tk.resample(src, tk.ResampleOptions(fps=10))
    whole = measure(src, new, skinned=False)
    monkeypatch.setattr(M, "SAMPLE_BUDGET", 1)   # 64-sample chunks
    monkeypatch.setattr(M, "CHUNK", 64)
    parts = measure(src, new, skinned=False)
    assert len(whole.channels) == len(parts.channels) > 10
    for a, b in zip(whole.channels, parts.channels):
        assert (a.max_distance, a.distance_time, a.worst_time) == (b.max_distance, b.distance_time, b.worst_time)
        assert a.max_angle_deg == b.max_angle_deg
        if a.rms_angle_deg is not None:
            assert np.isclose(a.rms_angle_deg, b.rms_angle_deg, rtol=1e-12)


def test_large_animations_are_measured_per_root_subtree(monkeypatch):
    """Past the budget, each root subtree is measured on its own dense set: the figures of
    a subtree equal those of measuring it alone, whatever the other subtrees' keys."""
    import tweenkit.measurement.metrics as M

    rng = np.random.default_rng(7)
    parents = {1: 0, 3: 2}                      # two chains: 0 -> 1 and 2 -> 3
    # Different ranges and keys per chain: measured together, each chain would be sampled
    # on the other's keys and grid too.
    src = {(i, "rotation"): _random_rotation_track(rng, keys=9 + 3 * i, duration=2.0 if i < 2 else 3.7)
           for i in range(4)}
    out = {k: Track(np.linspace(0, tr.end, 7), tr.evaluate(np.linspace(0, tr.end, 7)), "LINEAR", True)
           for k, tr in src.items()}
    monkeypatch.setattr(M, "SPLIT_BUDGET", 0)
    both = measure(_scene(src, parents), _scene(out, parents))
    for chain in ((0, 1), (2, 3)):
        own = {c: q for c, q in parents.items() if c in chain}
        alone = measure(_scene({k: v for k, v in src.items() if k[0] in chain}, own),
                        _scene({k: v for k, v in out.items() if k[0] in chain}, own))
        got = {c.node_index: c for c in both.channels if c.node_index in chain}
        for c in alone.channels:
            if c.node_index not in chain:
                continue
            g = got[c.node_index]
            # The means are over the samples: they tell which dense set was used.
            assert (g.max_angle_deg, g.worst_time, g.mean_angle_deg, g.max_distance, g.distance_time) == \
                (c.max_angle_deg, c.worst_time, c.mean_angle_deg, c.max_distance, c.distance_time)
            assert g.max_angle_deg > 0.01


def test_constant_curves_are_broadcast_exactly():
    from tweenkit.measurement.metrics import _evaluate, _split_constant
    from tweenkit.model.kernels import evaluate_tracks

    q = np.array([0.0, 0.0, 0.6, 0.9], dtype=np.float32)   # non-unit, as files may hold
    times = np.array([0.0, 0.5, 2.0])
    tangent = np.ones((3, 4))
    tracks = {
        (0, "rotation"): Track(times, np.tile(q, (3, 1)), "LINEAR", True),
        (0, "translation"): Track(times, np.tile([1.0, 2.0, 3.0], (3, 1)), "STEP", False),
        # equal points with non-zero tangents: a curve that moves, not a constant
        (1, "rotation"): Track(times, np.tile(q, (3, 1)), "CUBICSPLINE", True, in_tangents=tangent,
                               out_tangents=tangent),
        (1, "translation"): Track(times, [[0.0, 0, 0], [1, 0, 0], [0, 0, 0]], "LINEAR", False),
    }
    const, live = _split_constant(tracks)
    assert set(const) == {(0, "rotation"), (0, "translation")}
    t = np.linspace(-1.0, 3.0, 41)
    got, want = _evaluate(live, const, t), evaluate_tracks(tracks, t)
    for key in tracks:
        assert np.array_equal(got[key], want[key]), key


# morph-target weights -------------------------------------------------------------------------


def _weights_track(rng, keys=15, targets=3, duration=2.0):
    t = np.sort(rng.uniform(0, duration, keys))
    t[0], t[-1] = 0.0, duration
    return Track(t, rng.uniform(0, 1, (keys, targets)), "LINEAR")


def _lerp(track: Track, t: np.ndarray) -> np.ndarray:
    """Independent LINEAR evaluation of a weights track: np.interp per target (clamped ends)."""
    return np.stack([np.interp(t, track.times, track.values[:, i]) for i in range(track.values.shape[1])], axis=1)


@pytest.mark.parametrize("seed", range(4))
def test_weight_error_agrees_with_dense_numpy_interpolation(seed):
    rng = np.random.default_rng(seed)
    src = _weights_track(rng)
    t_out = np.linspace(0, 2.0, 7)
    out = Track(t_out, _lerp(src, t_out), "LINEAR")
    report = measure(_scene({(0, "weights"): src}), _scene({(0, "weights"): out}), shell_distance=1.0)
    (ch,) = report.channels
    dense = np.linspace(0, 2.0, 40001)
    diff = np.abs(_lerp(src, dense) - _lerp(out, dense))          # (T, targets), absolute weight units
    per_sample = diff.max(axis=1)
    i = int(np.argmax(per_sample))
    assert abs(ch.max_weight_error - per_sample[i]) < 1e-3
    at = np.array([ch.worst_time])                               # the reported worst is a true error there
    assert abs(np.abs(_lerp(src, at) - _lerp(out, at))[0, ch.worst_target] - ch.max_weight_error) < 1e-12
    assert ch.max_value_error == ch.max_weight_error
    assert ch.worst_target == int(np.argmax(diff[i]))
    assert abs(ch.worst_time - dense[i]) < 0.01
    # time averages on the dense set (keys and midpoints weigh a little more than a uniform grid)
    assert abs(ch.mean_weight_error - per_sample.mean()) < 0.05 * per_sample.mean()
    assert abs(ch.rms_weight_error - np.sqrt((per_sample ** 2).mean())) < 0.05 * per_sample.max()
    assert ch.max_angle_deg is None and ch.mean_angle_deg is None
    s = report.summary
    assert s["max_weight_error"] == ch.max_weight_error
    assert s["worst_weight"] == {"animation": "a", "node": "n0", "node_index": 0, "target": ch.worst_target,
                                 "time": ch.worst_time}
    assert s["max_angle_deg"] is None and s["worst"] is None      # no rotation channel: nothing measured


def test_weight_error_names_the_target_that_strays():
    t = np.array([0.0, 1.0, 2.0])
    src = Track(t, np.array([[0.0, 0.0, 0.0], [0.2, 0.9, 0.1], [0.0, 0.0, 0.0]]), "LINEAR")
    cand = Track(t, np.array([[0.0, 0.0, 0.0], [0.2, 0.5, 0.15], [0.0, 0.0, 0.0]]), "LINEAR")
    (ch,) = measure(_scene({(0, "weights"): src}), _scene({(0, "weights"): cand})).channels
    assert abs(ch.max_weight_error - 0.4) < 1e-12
    assert ch.worst_target == 1 and ch.worst_time == 1.0
    # per sample the worst target's |dw|: a triangle 0 -> 0.4 -> 0, mean 0.2, rms 0.4/sqrt(3)
    assert abs(ch.mean_weight_error - 0.2) < 2e-3
    assert abs(ch.rms_weight_error - 0.4 / np.sqrt(3)) < 2e-3


def test_weight_figures_are_none_on_other_channels_and_summary_without_weights():
    rng = np.random.default_rng(3)
    src = _random_rotation_track(rng)
    report = measure(_scene({(0, "rotation"): src}), _scene({(0, "rotation"): src}))
    (ch,) = report.channels
    assert (ch.max_weight_error, ch.mean_weight_error, ch.rms_weight_error, ch.worst_target) == (None,) * 4
    assert report.summary["max_weight_error"] is None and report.summary["worst_weight"] is None
    assert report.summary["max_angle_deg"] == 0.0


def test_summary_of_nothing_measured_is_null():
    empty = Scene(path="e", format="test", nodes=[Node(index=0, name="n0")], animations=[])
    s = measure(empty, empty).summary
    assert s["channels"] == 0
    assert s["max_angle_deg"] is None and s["max_distance"] is None and s["max_weight_error"] is None


@pytest.mark.corpus
@pytest.mark.parametrize("name", ["AnimatedMorphCube/AnimatedMorphCube.glb", "BlenderIO_01_cs_morph/01_cs_morph.gltf",
                                  "BlenderIO_01_morphed_cube/01_morphed_cube.gltf",
                                  "BlenderIO_01_morphed_cube_no_uv/01_morphed_cube_no_uv.gltf",
                                  "BlenderIO_01_morphed_triangle/01_morphed_triangle.gltf"])
def test_corpus_morph_weights_at_5_fps_against_numpy(name):
    """The resampled weights against the source, both evaluated here (np.interp for LINEAR, the
    Hermite form for CUBICSPLINE), at 20 kHz."""
    scene = tk.load(CORPUS / "gltf" / name)
    new, _ = tk.resample(scene, tk.ResampleOptions(fps=5))
    report = measure(scene, new)
    rows = [c for c in report.channels if c.path == "weights"]
    assert rows
    for ch in rows:
        src = next(c.track for c in scene.animations[ch.animation_index].channels
                   if c.node == ch.node_index and c.path == "weights")
        out = next(c.track for c in new.animations[ch.animation_index].channels
                   if c.node == ch.node_index and c.path == "weights")
        assert out.interpolation == "LINEAR"
        dense = np.linspace(src.times[0], src.times[-1], 20001)
        ref = _lerp(src, dense) if src.interpolation == "LINEAR" else _hermite(src, dense)
        oracle = np.abs(ref - _lerp(out, dense)).max()
        assert abs(ch.max_weight_error - oracle) < 1e-3 + 0.01 * oracle
        if src.interpolation == "CUBICSPLINE" or src.keys > 10:   # 5 fps really loses something there
            assert ch.max_weight_error > 0.001


def _hermite(track: Track, t: np.ndarray) -> np.ndarray:
    """glTF 2.0 Appendix C cubic Hermite (with the key-spacing factor), written out here."""
    k = np.clip(np.searchsorted(track.times, t, side="right") - 1, 0, len(track.times) - 2)
    t0, t1 = track.times[k], track.times[k + 1]
    td = t1 - t0
    s = np.clip((t - t0) / td, 0, 1)[:, None]
    p0, p1 = track.values[k], track.values[k + 1]
    m0, m1 = track.out_tangents[k] * td[:, None], track.in_tangents[k + 1] * td[:, None]
    s2, s3 = s * s, s * s * s
    return (2 * s3 - 3 * s2 + 1) * p0 + (s3 - 2 * s2 + s) * m0 + (-2 * s3 + 3 * s2) * p1 + (s3 - s2) * m1
