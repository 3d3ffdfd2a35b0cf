"""Keyframe reduction: the error bound holds on the dense set of the error report.

The oracle is :func:`tweenkit.measurement.metrics.measure` (angles) and an independent
dense evaluation here (Euclidean translation distance, relative scale error),
both on every key, every midpoint and a 240 Hz grid, exactly as the report
samples. Every test also checks that no channel gains keys and that LINEAR
and STEP channels keep a subset of their key times.
"""
from __future__ import annotations

import numpy as np
import pytest
from helpers import make_scene, run_validator
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

import tweenkit as tk
from tweenkit.errors import UsageError
from tweenkit.maths import quat as Q
from tweenkit.measurement.metrics import measure
from tweenkit.model.curves import Track
from tweenkit.model.pose import channel_map
from tweenkit.model.sampling import dense_times
from tweenkit.model.scene import Animation, Channel, Node, Scene
from tweenkit.operations.reduce import ReduceOptions, reduce_scene

#: Hypothesis runs a fixed, derandomized set of examples: the suite is deterministic.
HYP = settings(max_examples=60, deadline=None, derandomize=True,
               suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


# --------------------------------------------------------------------------- helpers

def _scene(channels, nodes=None, parents=None, name="s") -> Scene:
    """A bare scene of one animation; ``channels`` is a list of (node, path, Track)."""
    n = 1 + max(c[0] for c in channels)
    parents = parents or {}
    nodes = nodes or [Node(index=i, name=f"n{i}", parent=parents.get(i),
                           translation=np.array([0.0, 1.0, 0.0]) * (i > 0)) for i in range(n)]
    for c, p in parents.items():
        nodes[p].children.append(c)
    anim = Animation("a", 0, [Channel(node=k, path=p, track=t, where=f"/animations/0/channels/{i}")
                              for i, (k, p, t) in enumerate(channels)])
    return Scene(path=name, format="test", nodes=nodes, animations=[anim])


def _dense_errors(src: Scene, red: Scene) -> dict:
    """(anim index, node, path) -> largest error on the report's dense set, in the path's unit."""
    out = {}
    for a, b in zip(src.animations, red.animations):
        ref, cand = channel_map(a), channel_map(b)
        t = dense_times([tr.times for tr in ref.values()] + [tr.times for tr in cand.values()])
        for key, tr in ref.items():
            node = src.nodes[key[0]]
            rv = tr.evaluate(t)
            if key in cand:
                cv = cand[key].evaluate(t)
            else:
                cv = np.broadcast_to({"rotation": node.rotation, "translation": node.translation,
                                      "scale": node.scale}[key[1]], rv.shape)
            if key[1] == "rotation":
                e = np.degrees(Q.angle(rv, cv))
            elif key[1] == "translation":
                e = np.linalg.norm(rv - cv, axis=1)
            elif key[1] == "scale":
                e = (np.abs(rv - cv) / np.maximum(np.abs(rv), 1e-6)).max(axis=1)
            else:
                e = np.abs(rv - cv).max(axis=1)
            out[(a.index, key[0], key[1])] = float(e.max())
    return out


def _assert_reduction(src: Scene, red: Scene, summary, opts: ReduceOptions, *, measured=None):
    """The guarantee, the key counts and the subset property."""
    bound = {"rotation": opts.max_angle_deg, "translation": opts.max_translation, "scale": opts.max_scale,
             "weights": opts.max_weight}
    errs = _dense_errors(src, red)
    for key, e in errs.items():
        b = bound[key[2]]
        if b is not None:
            assert e <= b, (key, e, b)
    report = measured or measure(src, red, skinned=False)
    for c in report.channels:
        if c.path == "rotation" and opts.max_angle_deg is not None:
            assert c.max_angle_deg <= opts.max_angle_deg, (c.node, c.max_angle_deg)
        if c.path == "translation" and opts.max_translation is not None:
            assert c.max_value_error <= opts.max_translation, (c.node, c.max_value_error)
        if opts.max_distance is not None:
            assert c.max_distance <= opts.max_distance, (c.node, c.path, c.max_distance)
    assert summary.bound_met
    for a, b in zip(src.animations, red.animations):
        after = {(c.node, c.path): c.track for c in b.channels}
        for ch in a.channels:
            new = after.get((ch.node, ch.path))
            if new is None:
                continue
            assert new.keys <= ch.track.keys, (ch.where, new.keys, ch.track.keys)
            if ch.track.interpolation != "CUBICSPLINE":
                src_t = np.asarray(ch.track.times, dtype=np.float32)
                assert np.all(np.isin(np.asarray(new.times, dtype=np.float32), src_t)), ch.where
            if new.rotation and new.keys > 1 and new is not ch.track:  # written tracks do not flip
                assert np.all(np.sum(new.values[1:] * new.values[:-1], axis=1) >= 0)
    assert summary.keys_out <= summary.keys_in


def _f32_times(raw) -> np.ndarray:
    t = np.unique(np.asarray(raw, dtype=np.float32)).astype(np.float64)
    return t


# --------------------------------------------------------------------------- strategies

@st.composite
def rotation_tracks(draw, interpolation="LINEAR"):
    n = draw(st.integers(2, 40))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    t = _f32_times(np.cumsum(rng.uniform(0.005, 0.3, n)) - 0.1)
    step = draw(st.sampled_from([0.02, 0.2, 0.8, 1.5]))  # radians per key, up to ~86°
    rv = rng.normal(size=(len(t), 3)) * step
    q = [Rotation.identity()]
    for r in Rotation.from_rotvec(rv[1:]):
        q.append(r * q[-1])
    quats = Rotation.concatenate(q).as_quat()
    if draw(st.booleans()):  # hold some keys: plateaus
        hold = rng.random(len(t)) < 0.3
        for k in range(1, len(t)):
            if hold[k]:
                quats[k] = quats[k - 1]
    flips = rng.random(len(t)) < draw(st.sampled_from([0.0, 0.5]))
    quats[flips] *= -1.0
    quats = np.asarray(quats, dtype=np.float32).astype(np.float64)
    if interpolation == "CUBICSPLINE":
        tan = rng.normal(size=quats.shape) * draw(st.sampled_from([0.0, 0.3, 2.0]))
        return Track(t, quats, "CUBICSPLINE", True, in_tangents=tan, out_tangents=tan)
    return Track(t, Q.normalize(quats), interpolation, True)


@st.composite
def vector_tracks(draw, path, interpolation="LINEAR"):
    n = draw(st.integers(2, 40))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    t = _f32_times(np.cumsum(rng.uniform(0.005, 0.3, n)))
    smooth = draw(st.booleans())
    if smooth:
        v = np.stack([np.sin(t * f) for f in rng.uniform(0.3, 4.0, 3)], axis=1)
    else:
        v = np.cumsum(rng.normal(size=(len(t), 3)) * 0.1, axis=0)
    if path == "scale":
        v = 1.0 + 0.5 * v * draw(st.sampled_from([0.0, 0.01, 1.0]))
    v = np.asarray(v, dtype=np.float32).astype(np.float64)
    if interpolation == "CUBICSPLINE":
        tan = rng.normal(size=v.shape) * 0.5
        return Track(t, v, "CUBICSPLINE", False, in_tangents=tan, out_tangents=tan)
    return Track(t, v, interpolation, False)


# --------------------------------------------------------------------------- random curves

@HYP
@given(track=rotation_tracks(), bound=st.sampled_from([0.001, 0.05, 0.5, 5.0]))
def test_random_linear_rotations_stay_within_the_bound(track, bound):
    src = _scene([(0, "rotation", track)])
    opts = ReduceOptions(max_angle_deg=bound)
    red, summary = reduce_scene(src, opts)
    _assert_reduction(src, red, summary, opts)


@HYP
@given(track=rotation_tracks(), bound=st.sampled_from([0.01, 0.3, 3.0]))
def test_flipping_keys_changes_nothing(track, bound):
    rng = np.random.default_rng(len(track.times))
    flipped = Track(track.times, np.where(rng.random((track.keys, 1)) < 0.5, -1.0, 1.0) * track.values,
                    "LINEAR", True)
    opts = ReduceOptions(max_angle_deg=bound)
    a, _ = reduce_scene(_scene([(0, "rotation", track)]), opts)
    b, _ = reduce_scene(_scene([(0, "rotation", flipped)]), opts)
    ta = [c.track for c in a.animations[0].channels]
    tb = [c.track for c in b.animations[0].channels]
    assert len(ta) == len(tb)
    for x, y in zip(ta, tb):
        assert np.array_equal(x.times, y.times)
        assert np.degrees(Q.angle(x.values, y.values)).max() < 1e-9


@HYP
@given(interp=st.sampled_from(["STEP", "CUBICSPLINE"]), data=st.data(),
       bound=st.sampled_from([0.05, 1.0, 10.0]))
def test_random_step_and_cubic_rotations(interp, data, bound):
    track = data.draw(rotation_tracks(interp))
    src = _scene([(0, "rotation", track)])
    opts = ReduceOptions(max_angle_deg=bound)
    red, summary = reduce_scene(src, opts)
    _assert_reduction(src, red, summary, opts)
    (c,) = summary.channels
    if interp == "STEP":
        assert c.interpolation_out in ("STEP", None)


@HYP
@given(path=st.sampled_from(["translation", "scale"]), interp=st.sampled_from(["LINEAR", "STEP", "CUBICSPLINE"]),
       data=st.data(), bound=st.sampled_from([1e-4, 1e-2, 0.2]))
def test_random_translations_and_scales(path, interp, data, bound):
    track = data.draw(vector_tracks(path, interp))
    src = _scene([(0, path, track)])
    opts = ReduceOptions(max_translation=bound, max_scale=bound)
    red, summary = reduce_scene(src, opts)
    _assert_reduction(src, red, summary, opts)


@settings(HYP, max_examples=25)
@given(rot=rotation_tracks(), tr=vector_tracks("translation"), child=rotation_tracks(),
       d=st.sampled_from([1e-3, 1e-2, 0.1]))
def test_random_hierarchy_within_max_distance(rot, tr, child, d):
    src = _scene([(0, "rotation", rot), (0, "translation", tr), (1, "rotation", child)], parents={1: 0})
    opts = ReduceOptions(max_angle_deg=None, max_translation=None, max_scale=None, max_distance=d, shell_distance=0.5)
    red, summary = reduce_scene(src, opts)
    report = measure(src, red, shell_distance=0.5, skinned=False)
    _assert_reduction(src, red, summary, opts, measured=report)
    assert all(c.max_distance is not None and c.max_distance <= d for c in summary.channels)


# --------------------------------------------------------------------------- exact cases

def _rot_y(deg):
    return Q.from_axis_angle([0.0, 1.0, 0.0], np.radians(np.asarray(deg, dtype=float)))


def test_step_keeps_the_keys_where_the_value_changes():
    t = np.arange(7, dtype=float)
    q = _rot_y([0, 0, 30, 30, 30, 60, 60])
    q[3] *= -1  # the same rotation, other sign
    src = _scene([(0, "rotation", Track(t, q, "STEP", True)),
                  (0, "translation", Track(t, [[0, 0, 0]] * 2 + [[1, 0, 0]] * 5, "STEP"))])
    red, summary = reduce_scene(src, ReduceOptions())
    rot, tr = red.animations[0].channels
    assert rot.track.interpolation == "STEP" and list(rot.track.times) == [0, 2, 5, 6]
    assert list(tr.track.times) == [0, 2, 6]
    _assert_reduction(src, red, summary, ReduceOptions())


def test_linear_ramp_reduces_to_its_ends():
    t = np.linspace(0, 2, 49)
    src = _scene([(0, "rotation", Track(t, _rot_y(np.linspace(0, 90, 49)), "LINEAR", True)),
                  (0, "translation", Track(t, np.outer(t, [1.0, 2.0, 0.0]), "LINEAR"))])
    red, summary = reduce_scene(src, ReduceOptions(max_angle_deg=1e-3))
    assert [c.track.keys for c in red.animations[0].channels] == [2, 2]
    assert [c.action for c in summary.channels] == ["reduced", "reduced"]


def test_constant_tracks_collapse_or_drop():
    t = np.linspace(0, 2, 9)
    still = Track(t, np.repeat(_rot_y([20])[None], 9, axis=0).reshape(9, 4), "LINEAR", True)
    rest = Track(t, np.repeat([[0.0, 0.0, 0.0, 1.0]], 9, axis=0), "LINEAR", True)
    moving = Track(t, _rot_y(np.linspace(0, 90, 9)), "LINEAR", True)
    src = _scene([(0, "rotation", moving), (1, "rotation", still), (2, "rotation", rest)])
    red, summary = reduce_scene(src, ReduceOptions())
    assert [c.action for c in summary.channels] == ["reduced", "constant", "dropped"]
    assert [c.keys_out for c in summary.channels] == [2, 1, 0]
    assert len(red.animations[0].channels) == 2
    _assert_reduction(src, red, summary, ReduceOptions())
    red, summary = reduce_scene(src, ReduceOptions(keep_constant=True))
    assert [c.keys_out for c in summary.channels] == [2, 1, 1]


def test_constant_tracks_keep_the_animation_range():
    short = Track([0.0, 1.0], _rot_y([0, 90]), "LINEAR", True)
    long_rest = Track(np.linspace(0, 3, 7), np.repeat([[0.0, 0.0, 0.0, 1.0]], 7, axis=0), "LINEAR", True)
    src = _scene([(0, "rotation", short), (1, "rotation", long_rest)])
    red, summary = reduce_scene(src, ReduceOptions())
    assert red.animations[0].end == 3.0 and red.animations[0].start == 0.0
    assert summary.channels[1].action == "constant" and summary.channels[1].keys_out == 2
    # An animation of nothing but rest poses keeps one channel, spanning its range.
    only = _scene([(0, "rotation", long_rest)])
    red, summary = reduce_scene(only, ReduceOptions())
    (ch,) = red.animations[0].channels
    assert (ch.track.start, ch.track.end, ch.track.keys) == (0.0, 3.0, 2)


def test_cubicspline_becomes_linear_when_that_is_shorter():
    # A spline through a straight line with tangents along it: two LINEAR keys say the same.
    t = np.linspace(0, 3, 16)
    v = np.outer(t, [1.0, -2.0, 0.5])
    tan = np.repeat([[1.0, -2.0, 0.5]], 16, axis=0)
    cubic = Track(t, v, "CUBICSPLINE", in_tangents=tan, out_tangents=tan)
    # A spline with overshooting tangents and few keys stays as it is.
    curvy = Track([0.0, 1.0, 2.0], [[0, 0, 0], [1, 0, 0], [0, 0, 0]], "CUBICSPLINE",
                  in_tangents=np.full((3, 3), 4.0), out_tangents=np.full((3, 3), -4.0))
    src = _scene([(0, "translation", cubic), (1, "translation", curvy)])
    opts = ReduceOptions(max_translation=1e-5)
    red, summary = reduce_scene(src, opts)
    a, b = summary.channels
    assert (a.action, a.interpolation_out, a.keys_out) == ("reduced", "LINEAR", 2)
    assert (b.action, b.interpolation_out, b.keys_out) == ("kept", "CUBICSPLINE", 3)
    assert red.animations[0].channels[1].track is curvy
    _assert_reduction(src, red, summary, opts)


def test_cubicspline_rotation_can_use_dense_sample_times():
    # A slow spin about Z with exact tangents, except one interval that bulges about X:
    # no chord between spline keys follows the bulge within 0.5°, so in-between
    # (dense sample) times become keys, and the result is still shorter than the spline.
    t = np.arange(31, dtype=float)
    ang = np.radians(3.0 * t)
    q = Q.from_axis_angle([0.0, 0.0, 1.0], ang)
    w = np.radians(3.0)
    tan = np.stack([np.zeros(31), np.zeros(31), 0.5 * w * np.cos(ang / 2), -0.5 * w * np.sin(ang / 2)], axis=1)
    out_t, in_t = tan.copy(), tan.copy()
    out_t[10, 0] += 0.3
    in_t[11, 0] -= 0.3
    src = _scene([(0, "rotation", Track(t, q, "CUBICSPLINE", True, in_tangents=in_t, out_tangents=out_t))])
    opts = ReduceOptions(max_angle_deg=0.5)
    red, summary = reduce_scene(src, opts)
    (c,) = summary.channels
    _assert_reduction(src, red, summary, opts)
    assert (c.action, c.interpolation_out) == ("reduced", "LINEAR") and c.keys_out < 31
    times = red.animations[0].channels[0].track.times
    inside = times[(times > 10) & (times < 11)]
    assert len(inside) >= 2 and not np.any(np.isin(inside, t))


def test_weights_are_kept_unless_bounded():
    t = np.linspace(0, 1, 11)
    w = np.stack([t, 1 - t], axis=1)
    src = _scene([(0, "weights", Track(t, w, "LINEAR"))])
    red, summary = reduce_scene(src, ReduceOptions())
    assert red.animations[0].channels[0].track is src.animations[0].channels[0].track
    red, summary = reduce_scene(src, ReduceOptions(max_weight=1e-4))
    assert red.animations[0].channels[0].track.keys == 2


@pytest.mark.parametrize("kw, text", [
    ({"max_angle_deg": -1}, "`max_angle_deg` must be a non-negative number"),
    ({"max_angle_deg": float("nan")}, "`max_angle_deg` must be a non-negative number"),
    ({"max_angle_deg": 180.5}, "`max_angle_deg` must be at most 180 degrees, got 180.5"),
    ({"max_scale": "x"}, "`max_scale` must be a non-negative number, got 'x'"),
    ({"shell_distance": 0, "max_distance": 1}, "`shell_distance` must be a positive number"),
    ({"max_angle_deg": None, "max_translation": None, "max_scale": None}, "give at least one bound"),
    ({"animations": ("nope",)}, "no animation named or numbered 'nope'"),
])
def test_bad_options(kw, text):
    src = _scene([(0, "rotation", Track([0.0, 1.0], _rot_y([0, 10]), "LINEAR", True))])
    with pytest.raises(UsageError, match=text):
        reduce_scene(src, ReduceOptions(**kw))


def test_deterministic():
    rng = np.random.default_rng(5)
    t = np.sort(rng.uniform(0, 4, 200))
    q = Rotation.from_rotvec(np.cumsum(rng.normal(size=(200, 3)) * 0.05, axis=0)).as_quat()
    src = _scene([(0, "rotation", Track(t, q, "LINEAR", True))])
    a, sa = reduce_scene(src, ReduceOptions(max_angle_deg=0.1))
    b, sb = reduce_scene(src, ReduceOptions(max_angle_deg=0.1))
    assert sa.to_dict() == sb.to_dict()
    ta, tb = a.animations[0].channels[0].track, b.animations[0].channels[0].track
    assert np.array_equal(ta.times, tb.times) and np.array_equal(ta.values, tb.values)


# --------------------------------------------------------------------------- files

@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    d = tmp_path_factory.mktemp("reduce_bench")
    common = ["--nodes", "10", "--keys", "300", "--duration", "10"]
    return {"plain": make_scene(d, "p.glb", *common), "flips": make_scene(d, "f.glb", *common, "--flips"),
            "dir": d}


def test_bench_scenes_with_and_without_flips(bench):
    opts = ReduceOptions(max_angle_deg=0.05)
    outs, counts = {}, {}
    for name in ("plain", "flips"):
        src = tk.load(bench[name])
        red, summary = reduce_scene(src, opts)
        out = tk.save(red, bench["dir"] / f"{name}_reduced.glb").files[-1]
        outs[name] = out
        back = tk.load(out)
        _assert_reduction(src, back, summary, opts)
        counts[name] = [c.keys_out for c in summary.channels]
        assert summary.keys_out < summary.keys_in
    assert counts["plain"] == counts["flips"]
    reports = run_validator(outs.values())
    for out in outs.values():
        assert reports[str(out)]["numErrors"] == 0, reports[str(out)]


def test_bench_scene_within_max_distance(bench):
    src = tk.load(bench["flips"])
    opts = ReduceOptions(max_angle_deg=None, max_translation=None, max_scale=None, max_distance=0.005)
    red, summary = reduce_scene(src, opts)
    out = tk.save(red, bench["dir"] / "dist.glb").files[-1]
    back = tk.load(out)
    report = measure(src, back, skinned=False)
    _assert_reduction(src, back, summary, opts, measured=report)
    assert max(c.max_distance for c in report.channels) <= 0.005
    assert summary.keys_out < summary.keys_in


def test_composes_with_resampling_against_the_source(bench):
    src = tk.load(bench["flips"])
    opts = ReduceOptions(max_angle_deg=0.05)
    fine, _ = tk.resample(src, tk.ResampleOptions(fps=120))
    red, summary = reduce_scene(fine, opts, reference=src)
    assert summary.bound_met
    report = measure(src, red, skinned=False)
    assert report.summary["max_angle_deg"] <= 0.05
    grid = np.asarray(fine.animations[0].channels[0].track.times, dtype=np.float32)
    for c in red.animations[0].channels:
        assert np.all(np.isin(np.asarray(c.track.times, dtype=np.float32), grid))
    assert summary.keys_out < sum(c.track.keys for c in src.animations[0].channels)
    # A coarse grid cannot follow the source within 0.05°: that is reported, not raised.
    coarse, _ = tk.resample(src, tk.ResampleOptions(fps=5))
    red, summary = reduce_scene(coarse, opts, reference=src)
    assert not summary.bound_met
    assert all(c.keys_out <= c.keys_in for c in summary.channels)


CHARACTERS = ["RiggedFigure/RiggedFigure.glb", "Robot/robot.glb", "SimpleSkin/SimpleSkin.gltf",
              "AssetGenerator_Animation_Node/Animation_Node_03.gltf",
              "AssetGenerator_Animation_Node/Animation_Node_05.gltf",
              "BlenderIO_01_cs_rotate/01_cs_rotate.gltf", "BlenderIO_24_animation_pointer/24_animation_pointer.gltf",
              "BlenderIO_06_parent-inverse-anim/06_parent-inverse-anim.gltf",
              "colored_cube_animated/colored_cube_animated.glb"]


@pytest.fixture(scope="module")
def corpus_reduced(corpus, tmp_path_factory):
    d = tmp_path_factory.mktemp("reduce_corpus")
    out = {}
    for rel in CHARACTERS:
        src_path = corpus / "gltf" / rel
        src = tk.load(src_path)
        red, summary = reduce_scene(src, ReduceOptions())
        path = tk.save(red, d / (src_path.stem + ".glb")).files[-1]
        out[rel] = (src_path, src, path, summary)
    return out


@pytest.mark.parametrize("rel", CHARACTERS)
def test_corpus_characters(corpus_reduced, rel):
    src_path, src, path, summary = corpus_reduced[rel]
    _assert_reduction(src, tk.load(path), summary, ReduceOptions())


def test_corpus_outputs_pass_the_validator(corpus_reduced):
    outs = [v[2] for v in corpus_reduced.values()]
    srcs = [v[0] for v in corpus_reduced.values()]
    reports = run_validator(outs + srcs)
    for src_path, _, path, _ in corpus_reduced.values():
        rep, before = reports[str(path)], reports[str(src_path)]
        assert rep["numErrors"] == 0, (path, rep["messages"][:5])
        assert rep["numWarnings"] <= before["numWarnings"], (path, rep["messages"][:5])


def test_robot_reduces_a_lot(corpus_reduced):
    summary = corpus_reduced["Robot/robot.glb"][3]
    assert summary.keys_out < 0.1 * summary.keys_in


@pytest.mark.parametrize("max_distance", [None, 0.01])
def test_large_animations_reduce_per_root_subtree(tmp_path, monkeypatch, max_distance):
    """Past the split budget, reduce works per root subtree on the very dense sets measure
    then samples: the bounds hold when measured, and each subtree's keys are what reducing
    it alone gives."""
    import tweenkit.measurement.metrics as M

    src = tk.load(make_scene(tmp_path, "two.glb", "--nodes", "40", "--keys", "60", "--duration", "3",
                             "--seed", "11", "--translations"))
    monkeypatch.setattr(M, "SPLIT_BUDGET", 0)
    assert M.splits_by_subtree(src, channel_map(src.animations[0]))
    opts = ReduceOptions(max_angle_deg=0.05, max_distance=max_distance)
    import tweenkit.operations.reduce as R

    jobs = []
    init = R._AnimationJob.__init__

    def counting(self, *a, **kw):
        init(self, *a, **kw)
        jobs.append({c.node for c in self.anim.channels})

    monkeypatch.setattr(R._AnimationJob, "__init__", counting)
    out, summary = reduce_scene(src, opts)
    assert sorted(min(n) for n in jobs) == [0, 20]   # one job per chain, each on its own keys
    report = measure(src, out, skinned=False)
    worst = max(c.max_angle_deg for c in report.channels if c.max_angle_deg is not None)
    assert worst <= 0.05 * (1 + 1e-6) and all(r.within_bound for r in summary.channels)
    if max_distance is not None:
        assert max(c.max_distance for c in report.channels) <= max_distance * (1 + 1e-6)
    assert sum(r.keys_out for r in summary.channels) < sum(r.keys_in for r in summary.channels)
    # The first subtree (nodes 0..19) reduced on its own gives the same keys.
    anim = src.animations[0]
    first = Animation(anim.name, anim.index, [c for c in anim.channels if c.node < 20])
    alone, _ = reduce_scene(src.replace_animations([first]), opts)
    got = {(c.node, c.path): c.track for c in out.animations[0].channels if c.node < 20}
    for c in alone.animations[0].channels:
        assert np.array_equal(got[(c.node, c.path)].times, c.track.times)
        assert np.array_equal(got[(c.node, c.path)].values, c.track.values)


def test_no_kept_segment_turns_by_180_degrees(tmp_path):
    """A spin keyed every 90° could be reduced to 0°, 180°, 360°, each chord exactly the source
    curve in float64; but a 180° chord's direction hangs on the sign of a rounded dot product,
    so a player (or USD) may turn it back. reduce keeps a key inside every such turn."""
    from helpers import rotation_file

    from tweenkit.operations.reduce import ReduceOptions, reduce_scene
    from tweenkit.operations.reduce_channel import MIN_CHORD_COS

    q = Rotation.from_euler("z", np.array([0, 90, 180, 270, 360])[:, None], degrees=True).as_quat()
    scene = tk.load(rotation_file(tmp_path, quats=q, times=(0.0, 0.25, 0.5, 0.75, 1.0)))
    new, summary = reduce_scene(scene, ReduceOptions(max_angle_deg=0.05))
    kept = Q.unflip(new.animations[0].channels[0].track.values)
    assert np.all(np.abs(np.einsum("ij,ij->i", kept[1:], kept[:-1])) >= MIN_CHORD_COS)
    out = tmp_path / "r.glb"
    tk.save(new, out)
    back = tk.load(out).animations[0].channels[0].track
    t = np.linspace(0, 1, 41)
    want = Rotation.from_euler("z", 360 * t[:, None], degrees=True).as_quat()
    assert np.degrees(Q.angle(back.evaluate(t), want)).max() < 1e-3
