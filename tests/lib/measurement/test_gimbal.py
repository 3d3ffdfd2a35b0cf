"""Gimbal-lock findings (tweenkit.measurement.gimbal) against scipy, analytic cases, bench scenes and the corpus.

scipy is the independent oracle, used by the tests only: for order ``ABC``
(A first, fixed axes) the middle angle is
``Rotation.from_quat(q).as_euler(order.lower())[:, 1]`` and the margin is
``90° - |b|``.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest
from helpers import CORPUS, make_scene
from scipy.spatial.transform import Rotation, Slerp

import tweenkit as tk
from tweenkit.errors import InputError, UsageError
from tweenkit.maths.euler import ORDERS
from tweenkit.measurement import gimbal as G
from tweenkit.measurement import gimbal_arcs as A
from tweenkit.model.curves import Track
from tweenkit.model.scene import Animation, Channel, Node, Scene

ROOT = Path(__file__).resolve().parents[3]
GIMBAL_DEMO = ROOT / "samples" / "gimbal_demo.gltf"
ANIM_NODE = CORPUS / "gltf" / "AssetGenerator_Animation_Node"

#: The issue's bound for our margin against scipy's on the same samples, degrees.
SCIPY_TOL_DEG = 0.1


def scipy_margin_deg(q, order: str) -> np.ndarray:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy warns "Gimbal lock detected" at exact lock
        b = Rotation.from_quat(q).as_euler(order.lower(), degrees=True)[:, 1]
    return 90.0 - np.abs(b)


def y_track(degrees, times, interpolation="LINEAR") -> Track:
    """Rotations about +Y by ``degrees`` (built with scipy, not tweenkit)."""
    q = Rotation.from_euler("y", np.asarray(degrees, dtype=float)[:, None], degrees=True).as_quat()
    if interpolation == "CUBICSPLINE":
        zero = np.zeros_like(q)
        return Track(times, q, interpolation, rotation=True, in_tangents=zero, out_tangents=zero)
    return Track(times, q, interpolation, rotation=True)


def random_track(seed: int, keys: int = 40, duration: float = 3.0) -> Track:
    """A wandering LINEAR rotation track with non-uniform key times."""
    rng = np.random.default_rng(seed)
    t = np.concatenate([[0.0], np.cumsum(rng.uniform(0.5, 1.5, keys - 1))])
    t = t / t[-1] * duration
    rv = np.cumsum(rng.normal(scale=0.35, size=(keys, 3)), axis=0)
    return Track(t, Rotation.from_rotvec(rv).as_quat(), "LINEAR", rotation=True)


def scene_of(*tracks, authored=None) -> Scene:
    nodes = [Node(index=i, name=f"n{i}") for i in range(len(tracks))]
    channels = [Channel(node=i, path="rotation", track=tr, where=f"/animations/0/channels/{i}",
                        source={} if authored is None else {"authored_order": authored})
                for i, tr in enumerate(tracks)]
    return Scene(path=Path("mem.gltf"), format="gltf", nodes=nodes, animations=[Animation("a", 0, channels)])


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    path = make_scene(tmp_path_factory.mktemp("gimbal"), "g.glb", "--nodes", "12", "--keys", "200",
                      "--duration", "10", "--gimbal-every", "4")
    return tk.load(path)


@pytest.fixture(scope="module")
def demo():
    return tk.load(GIMBAL_DEMO)


# --- the margin against scipy --------------------------------------------------

@pytest.mark.parametrize("order", ORDERS)
def test_margin_matches_scipy_on_the_same_dense_samples(order, demo, bench):
    tracks = [demo.animations[0].channels[0].track, random_track(1), random_track(2)]
    tracks += [c.track for c in bench.animations[0].channels[:5]]
    for track in tracks:
        (r,) = G.analyze_track(track, G.GimbalOptions(orders=(order,), keep_samples=True))
        t = r.samples.times
        ref = scipy_margin_deg(track.evaluate(t), order)
        ours = np.degrees(r.samples.margin)
        assert np.max(np.abs(ours - ref)) < SCIPY_TOL_DEG
        # The minimum is the continuous curve's (closed form on slerp arcs): no deeper than
        # the dense samples by more than the grid can miss, never shallower; scipy agrees
        # at the reported time itself.
        miss = np.degrees(A.Arcs(track).dense_miss(t))
        assert ref.min() - SCIPY_TOL_DEG - miss < r.min_margin_deg < ref.min() + 1e-9
        at_worst = scipy_margin_deg(track.evaluate([r.worst_time]), order)[0]
        assert abs(at_worst - r.min_margin_deg) < SCIPY_TOL_DEG
        assert r.margins_deg[order] == pytest.approx(r.min_margin_deg, abs=1e-9)
        assert r.flagged == (r.min_margin_deg < 10.0)


def test_dense_samples_hold_every_key_and_a_fine_grid(demo):
    track = demo.animations[0].channels[0].track
    (r,) = G.analyze_track(track, G.GimbalOptions(keep_samples=True))
    t = r.samples.times
    assert np.all(np.isin(track.times, t))
    assert np.max(np.diff(t)) <= 1 / 240 + 1e-12
    assert r.samples.angles.shape == (len(t), 3)


# --- analytic cases ------------------------------------------------------------

def test_yaw_through_lock_interval_flip_and_recommendation():
    # About +Y from 0 to 180 degrees in one LINEAR second: in XYZ the middle angle is the yaw,
    # which reaches lock at t = 0.5 s; the margin is below 10 degrees for yaw in (80, 100).
    (r,) = G.analyze_track(y_track([0.0, 90.0, 180.0], [0.0, 0.5, 1.0]), G.GimbalOptions(orders=("XYZ",)))
    assert r.flagged and r.min_margin_deg < 1e-6 and r.worst_time == pytest.approx(0.5)
    ((t0, t1),) = r.intervals
    assert t0 == pytest.approx(80 / 180, abs=1e-4) and t1 == pytest.approx(100 / 180, abs=1e-4)
    # The principal angles flip by 180 degrees (X and Z) as the yaw passes 90.
    (flip,) = r.euler_flips
    assert abs(flip - 0.5) <= 1 / 240 + 1e-9
    # Orders whose middle axis is not Y never come near lock; ties go to the first of ORDERS.
    assert r.recommended_order == "XZY" and r.recommended_margin_deg == pytest.approx(90.0, abs=1e-6)
    assert r.euler_method_applies and r.euler_vs_slerp_deg < 1e-3  # one axis: euler == slerp


def test_margin_thresholds_and_interval_edges():
    track = y_track([0.0, 90.0, 180.0], [0.0, 0.5, 1.0])
    (r,) = G.analyze_track(track, G.GimbalOptions(orders=("XYZ",), margin_deg=30.0, keep_samples=True))
    ((t0, t1),) = r.intervals
    assert t0 == pytest.approx(60 / 180, abs=1e-4) and t1 == pytest.approx(120 / 180, abs=1e-4)
    m = np.degrees(r.samples.margin)
    inside = (r.samples.times > t0) & (r.samples.times < t1)
    assert np.all(m[inside] < 30.0) and np.all(m[~inside] >= 30.0 - 1e-9)
    # An interval touching the range's end is closed by the end sample.
    (r,) = G.analyze_track(y_track([0.0, 90.0], [0.0, 1.0]), G.GimbalOptions(orders=("XYZ",), margin_deg=10.0))
    assert r.intervals == [(pytest.approx(80 / 90, abs=1e-4), 1.0)]
    # A zero threshold flags nothing; not flagged means no intervals.
    (r,) = G.analyze_track(track, G.GimbalOptions(orders=("XYZ",), margin_deg=0.0))
    assert not r.flagged and r.intervals == []


def test_a_360_degree_wrap_is_not_a_flip():
    # Three turns about X: in XYZ the first angle wraps at +-180 degrees, which is no flip.
    deg = np.linspace(0.0, 1080.0, 25)
    q = Rotation.from_euler("x", deg[:, None], degrees=True).as_quat()
    (r,) = G.analyze_track(Track(np.linspace(0, 3, 25), q, "LINEAR", rotation=True), G.GimbalOptions(orders=("XYZ",)))
    assert r.euler_flips == [] and not r.flagged and r.min_margin_deg == pytest.approx(90.0)


def test_near_lock_pass_is_a_flip_that_a_30fps_export_shows(demo):
    # gimbal_demo passes 0.13 degrees from lock twice. At 240 Hz the swing of X and Z is spread
    # over several samples (no neighbour step exceeds 90 degrees), but one 30 fps frame spans it.
    track = demo.animations[0].channels[0].track
    (r,) = G.analyze_track(track, G.GimbalOptions(orders=("XYZ",), keep_samples=True))
    assert len(r.euler_flips) == 2
    t30 = np.linspace(0.0, 2.0, 61)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ang = Rotation.from_quat(track.evaluate(t30)).as_euler("xyz", degrees=True)
    jump = np.abs((np.diff(ang, axis=0) + 180.0) % 360.0 - 180.0).max(axis=1)
    naive = t30[1:][jump > 90.0]
    assert len(naive) == 2
    for ours, theirs in zip(r.euler_flips, naive):
        assert theirs - 1 / 30 - 1e-9 <= ours <= theirs + 1e-9
    # Far from lock nothing flips.
    (r,) = G.analyze_track(track, G.GimbalOptions(orders=("YXZ",)))
    assert r.euler_flips == []


def test_euler_vs_slerp_matches_an_independent_computation():
    # Two keys; --method euler interpolates the XYZ angles linearly, glTF slerps.
    times = np.array([0.0, 1.0])
    ang = np.radians([[0.0, 0.0, 0.0], [90.0, 0.0, 90.0]])  # X first, then Z
    q = Rotation.from_euler("xyz", ang).as_quat()
    (r,) = G.analyze_track(Track(times, q, "LINEAR", rotation=True), G.GimbalOptions(orders=("XYZ",), keep_samples=True))
    t = r.samples.times
    euler = Rotation.from_euler("xyz", ang[0] + t[:, None] * (ang[1] - ang[0]))
    slerp = Slerp(times, Rotation.from_quat(q))(t)
    expected = np.degrees((euler.inv() * slerp).magnitude().max())
    assert expected > 5.0  # a real detour, so the comparison below means something
    assert r.euler_vs_slerp_deg == pytest.approx(expected, abs=1e-3)


@pytest.mark.parametrize("interp", ["STEP", "CUBICSPLINE"])
def test_euler_vs_slerp_is_zero_where_the_euler_method_does_not_apply(interp):
    (r,) = G.analyze_track(y_track([0.0, 50.0, 100.0], [0.0, 1.0, 2.0], interp), G.GimbalOptions(orders=("XYZ",)))
    assert r.euler_vs_slerp_deg == 0.0 and r.euler_method_applies is False
    assert r.flagged  # the margin is measured on the spec curve all the same


def test_single_key_and_non_rotation_channels():
    one = Track([0.5], Rotation.from_euler("y", [[89.0]], degrees=True).as_quat(), "LINEAR", rotation=True)
    (r,) = G.analyze_track(one, G.GimbalOptions(orders=("XYZ",)))
    assert r.flagged and r.min_margin_deg == pytest.approx(1.0) and r.worst_time == 0.5
    assert r.intervals == [(0.5, 0.5)] and r.euler_flips == []
    scene = scene_of(one)
    scene.animations[0].channels.append(Channel(node=0, path="translation", track=Track([0, 1], np.zeros((2, 3)))))
    assert [f.node for f in G.find_gimbal(scene)] == ["n0"]


# --- recommendation, orders, authored order, options --------------------------------

def test_recommended_order_is_never_worse_than_any_other(bench, demo):
    for scene in (bench, demo, tk.load(ROOT / "samples" / "tank.gltf")):
        findings = G.find_gimbal(scene, G.GimbalOptions(orders="all"))
        assert len(findings) == 6 * sum(c.path == "rotation" for a in scene.animations for c in a.channels)
        by_channel = {}
        for f in findings:
            by_channel.setdefault((f.animation_index, f.where), []).append(f)
        for group in by_channel.values():
            assert [f.order for f in group] == list(ORDERS)
            best = max(f.min_margin_deg for f in group)
            for f in group:
                assert f.recommended_margin_deg >= best - G.TIE_DEG
                assert f.recommended_margin_deg == pytest.approx(
                    next(g.min_margin_deg for g in group if g.order == f.recommended_order), abs=1e-9)


def test_a_tie_keeps_the_analysed_order():
    track = y_track([0.0, 90.0, 180.0], [0.0, 0.5, 1.0])
    results = {r.order: r for r in G.analyze_track(track, G.GimbalOptions(orders="all"))}
    assert results["YZX"].recommended_order == "YZX"  # 90 degrees: as good as any other
    assert results["XYZ"].recommended_order == "XZY"


def test_authored_order_is_the_default_and_explicit_orders_win():
    track = y_track([0.0, 90.0, 180.0], [0.0, 0.5, 1.0])
    (f,) = G.find_gimbal(scene_of(track, authored="zxy"))
    assert f.authored_order == "ZXY" and f.order == "ZXY" and not f.flagged
    (f,) = G.find_gimbal(scene_of(track, authored="ZXY"), G.GimbalOptions(orders=("XYZ",)))
    assert f.authored_order == "ZXY" and f.order == "XYZ" and f.flagged
    (f,) = G.find_gimbal(scene_of(track))
    assert f.authored_order is None and f.order == "XYZ"
    with pytest.raises(InputError, match="mem.gltf: /animations/0/channels/0: authored Euler order 'XYX'"):
        G.find_gimbal(scene_of(track, authored="XYX"))


def test_finding_json_keys_are_the_issues():
    (f,) = G.find_gimbal(scene_of(y_track([0.0, 90.0], [0.0, 1.0])))
    assert list(f.to_dict()) == ["animation", "animation_index", "node", "node_index", "order", "min_margin_deg",
                                 "worst_time", "flagged", "intervals", "euler_flips", "euler_vs_slerp_deg",
                                 "recommended_order", "recommended_margin_deg"]
    assert f.samples is None  # only kept when asked for


@pytest.mark.parametrize("kwargs,text", [
    ({"orders": "ABC"}, "`orders` must be one of XYZ, XZY, YXZ, YZX, ZXY, ZYX or all, got 'ABC'"),
    ({"orders": ()}, "`orders` needs at least one"),
    ({"margin_deg": -1}, "`margin_deg` must be a non-negative number, got -1"),
    ({"margin_deg": 90.5}, "`margin_deg` must be at most 90 degrees, got 90.5"),
    ({"margin_deg": float("nan")}, "`margin_deg` must be a non-negative number, got nan"),
    ({"margin_deg": "ten"}, "`margin_deg` must be a non-negative number, got 'ten'"),
    ({"rate": 0}, "`rate` must be a positive number, got 0"),
    ({"flip_window": -1.0}, "`flip_window` must be a positive number, got -1.0"),
    ({"keep_samples": 1}, "`keep_samples` must be true or false, got 1"),
])
def test_bad_options_raise_usage_errors(kwargs, text):
    with pytest.raises(UsageError, match=text.replace("(", r"\(")):
        G.find_gimbal(scene_of(y_track([0.0, 90.0], [0.0, 1.0])), G.GimbalOptions(**kwargs))


# --- bench scenes and the corpus -------------------------------------------------------

def test_bench_gimbal_nodes_are_flagged_in_xyz(bench):
    # make_scene's euler_zyx_to_quat(yaw, pitch, roll) is R = Rz(yaw) Ry(pitch) Rx(roll): our XYZ,
    # with the pitch sweeping to +-89.5 degrees. Other nodes wander at random: they are flagged
    # exactly when scipy, on the same samples, also finds them within the margin.
    findings = G.find_gimbal(bench, G.GimbalOptions(orders=("XYZ",), margin_deg=10.0))
    assert len(findings) == 12
    gimbal = [f for f in findings if f.node.endswith("_gimbal")]
    assert [f.node_index for f in gimbal] == [0, 4, 8]
    for f in gimbal:
        assert f.flagged and f.min_margin_deg == pytest.approx(0.5, abs=0.05)
        assert f.recommended_margin_deg > 10.0
    unflagged = 0
    for f in findings:
        if f.node.endswith("_gimbal"):
            continue
        track = bench.animations[0].channels[f.node_index].track
        from tweenkit.model.sampling import dense_times

        ref = scipy_margin_deg(track.evaluate(dense_times([track.times])), "XYZ").min()
        assert f.flagged == (ref < 10.0), (f.node, f.min_margin_deg, ref)
        unflagged += not f.flagged
    assert unflagged >= 4  # most wandering nodes stay clear, so the test can tell them apart


@pytest.mark.parametrize("name,interp", [("Animation_Node_01", "LINEAR"), ("Animation_Node_05", "CUBICSPLINE")])
def test_corpus_files_rotating_90_degrees_about_y_are_flagged(corpus, name, interp):
    scene = tk.load(ANIM_NODE / f"{name}.gltf")
    (ch,) = [c for a in scene.animations for c in a.channels if c.path == "rotation"]
    assert ch.track.interpolation == interp
    yaw = np.degrees(Rotation.from_quat(ch.track.values).as_rotvec())
    assert np.allclose(yaw[:, [0, 2]], 0.0) and np.allclose(np.abs(yaw[:, 1]).max(), 90.0, atol=1e-4)
    findings = {f.order: f for f in G.find_gimbal(scene, G.GimbalOptions(orders="all"))}
    for order in ("XYZ", "ZYX"):  # Y in the middle
        f = findings[order]
        assert f.flagged and f.min_margin_deg < 1e-3 and len(f.intervals) == 3
        assert f.recommended_order == "XZY" and f.recommended_margin_deg == pytest.approx(90.0, abs=1e-3)
    assert not any(findings[o].flagged for o in ("XZY", "YXZ", "YZX", "ZXY"))


def test_corpus_files_without_rotation_have_no_findings(corpus):
    for name in ("Animation_Node_00", "Animation_Node_02", "Animation_Node_03", "Animation_Node_04"):
        assert G.find_gimbal(tk.load(ANIM_NODE / f"{name}.gltf")) == []


def test_gimbal_demo_is_flagged_in_xyz_and_another_order_is_safe(demo):
    (f,) = G.find_gimbal(demo)
    assert f.order == "XYZ" and f.flagged and f.min_margin_deg < 1.0
    assert len(f.intervals) == 2 and len(f.euler_flips) == 2
    assert f.recommended_order != "XYZ" and f.recommended_margin_deg > 10.0
