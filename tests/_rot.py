"""Shared helpers for the maths tests: tolerances, hypothesis strategies, oracles.

Rotations are compared by *angle* (``tweenkit.maths.quat.angle``, itself checked
against scipy in ``test_quat.py``) or by rotation matrix, never by quaternion
components, because ``q`` and ``-q`` are the same rotation.

scipy (``scipy.spatial.transform``) is the independent oracle and is used by
the tests only.
"""
from __future__ import annotations

import numpy as np
from hypothesis import settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from tweenkit.maths import quat as Q

# --- tolerances -------------------------------------------------------------

#: Rotation angle (radians) between results of float64 maths that should agree.
#: Each float64 operation costs ~1e-16; chains of a few dozen stay below 1e-14.
#: 1e-9 rad leaves five orders of headroom yet is a million times smaller than
#: any convention mistake (wrong order, sign, handedness: >= 1e-3 rad).
ANGLE_TOL = 1e-9

#: Entries of rotation matrices (all in [-1, 1]) computed two ways in float64.
MATRIX_TOL = 1e-12

#: Unit length of float64 results (normalize, slerp, nlerp): a few ulps of 1.
NORM_TOL = 1e-12

#: Float32 storage rounds each component of a unit quaternion by <= 2^-24
#: (6e-8); as a rotation that is < 3e-7 rad. 1e-3 degrees is the budget the
#: resampler promises for "equals the source curve".
F32_ANGLE_TOL = np.deg2rad(1e-3)

#: Unit length of float32-quantized rotations: 4 components x 6e-8 each.
F32_NORM_TOL = 1e-6

# --- hypothesis ---------------------------------------------------------------

#: Property-test settings: deterministic (derandomize, no example database),
#: no per-example deadline (first calls import scipy), and few enough examples
#: that the suite stays fast.
PROPS = settings(max_examples=200, deadline=None, derandomize=True, database=None)

#: One quaternion component before normalization.
_component = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False, allow_subnormal=False)

#: Below this norm a drawn 4-vector is rejected: its direction is noise.
_MIN_DRAW_NORM = 1e-3


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    return v / np.linalg.norm(v)


#: Unit quaternions from 4 floats, away from zero norm. Hypothesis favours
#: edge values (0, +-1), so axis-aligned rotations, the identity and 180 degree
#: turns come up often.
unit_quats = (st.tuples(_component, _component, _component, _component)
              .filter(lambda v: np.linalg.norm(v) >= _MIN_DRAW_NORM)
              .map(_unit))

#: Interpolation parameters in [0, 1].
unit_t = st.floats(0.0, 1.0, allow_nan=False, allow_subnormal=False)


def quat_sequences(min_size: int = 2, max_size: int = 12):
    """(N, 4) arrays of unit quaternions."""
    return st.lists(unit_quats, min_size=min_size, max_size=max_size).map(np.array)


# --- oracles and small builders ----------------------------------------------

def sp(q) -> Rotation:
    """scipy Rotation of x, y, z, w quaternions (scipy's default scalar-last order)."""
    return Rotation.from_quat(np.asarray(q, dtype=np.float64))


def sp_angle(a, b) -> np.ndarray:
    """Angle (radians) between rotations, computed by scipy: |a^-1 b|."""
    return (sp(a).inv() * sp(b)).magnitude()


def axis_quat(axis, angle_rad) -> np.ndarray:
    """Quaternion of a rotation by ``angle_rad`` about ``axis``, built by hand (not via tweenkit)."""
    n = _unit(axis)
    half = 0.5 * np.asarray(angle_rad, dtype=np.float64)[..., None]
    return np.concatenate([n * np.sin(half), np.cos(half)], axis=-1)


def axis_matrix(axis: int, angle_rad: float) -> np.ndarray:
    """Elementary rotation matrix about coordinate axis 0/1/2, written out by hand."""
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    if axis == 0:
        return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
    if axis == 1:
        return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def max_angle(a, b) -> float:
    """Largest rotation angle between matching rows of two quaternion arrays."""
    return float(np.max(Q.angle(a, b)))
