"""The certified largest angle between arc curves against the dense reference (sampling)."""
from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from tweenkit.maths import quat as Q
from tweenkit.maths.arc_bounds import TOLERANCE, max_angle
from tweenkit.model.arcs import is_arc, largest_angles
from tweenkit.model.curves import Track

TOL_DEG = float(np.degrees(TOLERANCE))
#: Samples of the dense reference over the range.
DENSE = 20001


def _dense(ref, cand, lo, hi):
    """The reference path: both curves on a fine grid (plus their keys), the largest angle,
    and the most the grid can miss (half a step at the summed speed bound)."""
    keys = [c.times for c in (ref, cand) if isinstance(c, Track)]
    t = np.unique(np.concatenate([np.linspace(lo, hi, DENSE)] + [k[(k >= lo) & (k <= hi)] for k in keys]))
    ev = [c.evaluate(t) if isinstance(c, Track) else np.broadcast_to(c, (len(t), 4)) for c in (ref, cand)]
    theta = np.degrees(Q.angle(ev[0], ev[1]))
    speed = 0.0
    for c in (ref, cand):
        if isinstance(c, Track) and c.keys > 1 and c.interpolation == "LINEAR":
            dt = np.diff(c.times)
            turn = np.degrees(Q.angle(c.values[:-1], c.values[1:]))
            speed += float(np.max(np.where(dt > 0, turn / np.where(dt > 0, dt, 1.0), 0.0)))
    step = np.diff(t).max() if len(t) > 1 else 0.0
    return float(theta.max()), speed * step / 2.0


def _unit(rng, n):
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


@st.composite
def curves(draw):
    seed = draw(st.integers(0, 2 ** 32 - 1))
    rng = np.random.default_rng(seed)
    n = draw(st.integers(1, 12))
    times = np.sort(rng.uniform(0.0, 2.0, n))
    if n > 2 and draw(st.booleans()):                  # coincident key times
        times[n // 2] = times[n // 2 - 1]
    values = _unit(rng, n)
    if draw(st.booleans()):                            # q and -q: the same rotation
        values[rng.random(n) < 0.5] *= -1
    if n > 1 and draw(st.booleans()):                  # a near-antipodal segment (≈ 180° turn)
        axis = _unit(rng, 1)[0, :3]
        axis /= np.linalg.norm(axis)
        turn = Q.from_axis_angle(axis, np.pi - draw(st.floats(1e-6, 1e-2)))
        values[1] = Q.mul(values[0], turn)
    interp = draw(st.sampled_from(["LINEAR", "LINEAR", "STEP"]))
    return Track(times, values, interp, True)


@settings(max_examples=120, deadline=None, derandomize=True)
@given(curves(), curves(), st.booleans())
def test_bound_matches_the_dense_reference(ref, cand, rest):
    if rest:                                           # a missing channel: the rest value
        cand = cand.values[0].astype(np.float64)
    keys = np.concatenate([ref.times] + ([] if rest else [cand.times]))
    lo, hi = float(keys.min()), float(keys.max())
    (got,) = largest_angles([(ref, cand)], lo, hi)
    if hi == lo:
        assert got is None
        return
    value, when = got
    dense, gap = _dense(ref, cand, lo, hi)
    # Certified: within the tolerance of the supremum, which the dense max is below and
    # within the grid's own gap of.
    assert value >= dense - TOL_DEG - 1e-9
    assert value <= dense + gap + 1e-9
    assert lo <= when <= hi


def test_reported_time_reaches_the_reported_angle():
    rng = np.random.default_rng(3)
    ref = Track(np.linspace(0, 1, 5), _unit(rng, 5), "LINEAR", True)
    cand = Track(np.linspace(0, 1, 3), _unit(rng, 3), "LINEAR", True)
    value, when = largest_angles([(ref, cand)], 0.0, 1.0)[0]
    at = np.degrees(Q.angle(ref.evaluate([when]), cand.evaluate([when])))[0]
    assert abs(at - value) < 1e-9
    dense, _ = _dense(ref, cand, 0.0, 1.0)
    assert dense - TOL_DEG <= value


def test_inside_maximum_between_keys_is_found():
    # Opposite spins about Z at 170°/s: the angle 340 t folds at 180° at t = 0.529 s, far
    # from both keys (0° and 20° there).
    z = np.array([0.0, 0.0, 1.0])
    spin = [Q.from_axis_angle(z, np.radians(x)) for x in (0.0, 170.0, -170.0)]
    a = Track(np.array([0.0, 1.0]), np.stack([spin[0], spin[1]]), "LINEAR", True)
    b = Track(np.array([0.0, 1.0]), np.stack([spin[0], spin[2]]), "LINEAR", True)
    value, when = largest_angles([(a, b)], 0.0, 1.0)[0]
    dense, gap = _dense(a, b, 0.0, 1.0)
    assert abs(when - 180.0 / 340.0) < 1e-3
    assert dense - TOL_DEG <= value <= 180.0
    assert abs(value - 180.0) <= TOL_DEG


def test_a_curve_against_itself_needs_no_refinement():
    # theta = 0 everywhere while both turn fast: the relative-rate bound closes at once.
    rng = np.random.default_rng(7)
    tr = Track(np.linspace(0.0, 10.0, 301), Q.unflip(_unit(rng, 301)), "LINEAR", True)

    (value, _), = largest_angles([(tr, Track(tr.times.copy(), tr.values.copy(), "LINEAR", True))], 0.0, 10.0)
    assert value < 1e-6


def test_zero_length_and_jumps():
    q0, q1 = np.array([0.0, 0.0, 0.0, 1.0]), Q.from_axis_angle(np.array([0.0, 1.0, 0.0]), np.radians(40))
    # A jump at t = 0.5 (a repeated key time): the sup is the left limit, 40°.
    jump = Track(np.array([0.0, 0.5, 0.5, 1.0]), np.stack([q0, q1, q0, q0]), "LINEAR", True)
    value, when = largest_angles([(jump, q0)], 0.0, 1.0)[0]
    assert abs(value - 40.0) < 1e-9 and when == 0.5
    # One time only: nothing to bound.
    assert largest_angles([(Track(np.array([0.2]), q1[None], "LINEAR", True), q0)], 0.2, 0.2) == [None]


def test_groups_are_independent_and_empty_groups_are_minus_inf():
    rng = np.random.default_rng(0)
    p, q = _unit(rng, 3), _unit(rng, 3)
    a = (p, q, np.zeros(3), np.ones(3))
    b = (q, q, np.zeros(3), np.zeros(3))
    best, where, tau, gap = max_angle(a, b, np.array([0, 0, 2]), 3)
    assert np.isneginf(best[1]) and where[1] == -1
    # Group 2's interval: a goes from p to q, b holds q: the largest angle is at tau = 0.
    assert where[2] == 2 and tau[2] == 0.0
    assert abs(best[2] - Q.angle(p[2], q[2])) < 1e-12


def test_what_is_not_an_arc():
    rng = np.random.default_rng(1)
    v = _unit(rng, 3)
    assert is_arc(Track(np.arange(3.0), v, "LINEAR", True))
    assert is_arc(Track(np.arange(3.0), v, "STEP", True))
    assert not is_arc(Track(np.arange(3.0), v * 1.01, "LINEAR", True))      # not unit
    cubic = Track(np.arange(3.0), v, "CUBICSPLINE", True, in_tangents=np.zeros((3, 4)), out_tangents=np.zeros((3, 4)))
    assert not is_arc(cubic)
    assert is_arc(v[0]) and not is_arc(np.zeros(3))
