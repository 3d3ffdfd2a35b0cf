"""Vectorized unit-quaternion maths.

Conventions (see CONTRIBUTING.md):

* A quaternion is the last axis of a float array, shape ``(..., 4)``, in glTF
  order **x, y, z, w** (scalar last, as scipy's default).
* The unit quaternion ``(sin(θ/2) n, cos(θ/2))`` is the *active* rotation by
  angle θ (radians, right-handed) about the unit axis n.
* Products are Hamilton products; ``mul(a, b)`` applies ``b`` first, exactly
  like the matrix product ``A @ B`` of column-vector rotation matrices.
* Points rotate as ``p' = q p q⁻¹``.
* ``q`` and ``-q`` are the same rotation. Functions that compare rotations
  (:func:`angle`) are sign-blind; functions that *interpolate* take the short
  arc unless told otherwise.

Everything computes in float64 and broadcasts over leading axes. Inputs are
*not* checked for unit length unless a docstring says so: pass non-unit input
to :func:`normalize` first.
"""
from __future__ import annotations

import numpy as np

from tweenkit.errors import TweenkitError


class DegenerateQuaternionError(TweenkitError, ValueError):
    """A quaternion of (near) zero length has no rotation to normalize to."""

    def __init__(self, indices: np.ndarray):
        self.indices = indices
        shown = ", ".join(str(tuple(int(v) for v in i) if len(i) > 1 else int(i[0]))
                          for i in indices[:5])
        more = "" if len(indices) <= 5 else f" and {len(indices) - 5} more"
        super().__init__(f"zero-length quaternion at index {shown}{more}")


#: Below this norm a quaternion is treated as zero length.
ZERO_NORM = 1e-12


def as_quat(q, name: str = "quat") -> np.ndarray:
    """Return ``q`` as a float64 array of shape ``(..., 4)`` or raise ValueError."""
    arr = np.asarray(q, dtype=np.float64)
    if arr.ndim == 0 or arr.shape[-1] != 4:
        raise ValueError(f"Expected `{name}` to have shape (..., 4), got {arr.shape}.")
    return arr


def identity(shape: tuple[int, ...] = ()) -> np.ndarray:
    """Identity rotations of the given leading shape."""
    out = np.zeros(tuple(shape) + (4,))
    out[..., 3] = 1.0
    return out


def mul(a, b) -> np.ndarray:
    """Hamilton product ``a * b`` (apply ``b`` first, then ``a``)."""
    a = as_quat(a, "a")
    b = as_quat(b, "b")
    ax, ay, az, aw = np.moveaxis(a, -1, 0)
    bx, by, bz, bw = np.moveaxis(b, -1, 0)
    return np.stack([
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ], axis=-1)


def conj(q) -> np.ndarray:
    """Conjugate ``(-v, w)``; the inverse of a *unit* quaternion."""
    q = as_quat(q)
    out = q.copy()
    out[..., :3] *= -1.0
    return out


def inv(q) -> np.ndarray:
    """Inverse ``q* / |q|²`` of any non-zero quaternion."""
    q = as_quat(q)
    return conj(q) / np.sum(q * q, axis=-1, keepdims=True)


def norm(q) -> np.ndarray:
    """Euclidean length, shape ``(...)``."""
    return np.linalg.norm(as_quat(q), axis=-1)


def normalize(q, *, return_mask: bool = False):
    """Scale to unit length.

    Zero-length input (norm below :data:`ZERO_NORM`) has no direction. By
    default it raises :class:`DegenerateQuaternionError` naming the indices;
    with ``return_mask=True`` those entries become the identity and a boolean
    mask of them is returned as a second value, so callers can report them as
    data.
    """
    q = as_quat(q)
    # einsum: the sum of squares without np.linalg.norm's temporaries (faster on stacks).
    n = np.sqrt(np.einsum("...i,...i->...", q, q))[..., None]
    zero = n[..., 0] < ZERO_NORM
    if np.any(zero):
        if not return_mask:
            raise DegenerateQuaternionError(np.argwhere(zero))
        out = np.where(zero[..., None], identity(q.shape[:-1]), q / np.where(n < ZERO_NORM, 1.0, n))
        return out, zero
    out = q / n
    return (out, zero) if return_mask else out


def dot(a, b) -> np.ndarray:
    """4D dot product, shape ``(...)``."""
    return np.sum(as_quat(a, "a") * as_quat(b, "b"), axis=-1)


def rotate(q, v) -> np.ndarray:
    """Rotate vectors ``v`` (shape ``(..., 3)``) by unit quaternions: ``q v q⁻¹``.

    Uses the expanded form ``v + 2w (u × v) + 2 u × (u × v)`` with ``u`` the
    vector part, which equals the sandwich product for unit ``q``.
    """
    q = as_quat(q)
    v = np.asarray(v, dtype=np.float64)
    if v.shape[-1] != 3:
        raise ValueError(f"Expected `v` to have shape (..., 3), got {v.shape}.")
    u = q[..., :3]
    w = q[..., 3:]
    t = 2.0 * np.cross(u, v)
    return v + w * t + np.cross(u, t)


def to_matrix(q) -> np.ndarray:
    """Rotation matrices ``(..., 3, 3)`` of unit quaternions (Rodrigues' formula)."""
    q = as_quat(q)
    # Scaled by sqrt(2), each product p_i p_j is already 2 q_i q_j: fewer passes per entry.
    x, y, z, w = np.moveaxis(q * np.sqrt(2.0), -1, 0)
    xx, yy, zz = x * x, y * y, z * z
    xy, xz, yz = x * y, x * z, y * z
    wx, wy, wz = w * x, w * y, w * z
    m = np.empty(q.shape[:-1] + (3, 3))
    np.subtract(1.0, np.add(yy, zz), out=m[..., 0, 0])
    np.subtract(xy, wz, out=m[..., 0, 1])
    np.add(xz, wy, out=m[..., 0, 2])
    np.add(xy, wz, out=m[..., 1, 0])
    np.subtract(1.0, np.add(xx, zz), out=m[..., 1, 1])
    np.subtract(yz, wx, out=m[..., 1, 2])
    np.subtract(xz, wy, out=m[..., 2, 0])
    np.add(yz, wx, out=m[..., 2, 1])
    np.subtract(1.0, np.add(xx, yy), out=m[..., 2, 2])
    return m


def from_matrix(m) -> np.ndarray:
    """Unit quaternions of rotation matrices ``(..., 3, 3)``, with ``w >= 0``.

    Shepperd's method: of the four algebraically equal forms, each entry uses
    the one whose pivot (``1 + trace`` or ``1 + 2 m_ii - trace``) is largest,
    so no square root is taken of a small number. Input is assumed to be a
    proper rotation; the result is renormalized to absorb slight
    non-orthogonality.
    """
    m = np.asarray(m, dtype=np.float64)
    if m.shape[-2:] != (3, 3):
        raise ValueError(f"Expected `matrix` to have shape (..., 3, 3), got {m.shape}.")
    tr = m[..., 0, 0] + m[..., 1, 1] + m[..., 2, 2]
    pivots = np.stack([m[..., 0, 0], m[..., 1, 1], m[..., 2, 2], tr], axis=-1)
    choice = np.argmax(pivots, axis=-1)
    q = np.empty(m.shape[:-2] + (4,))
    # Case w largest.
    s = choice == 3
    q[s, 0] = m[s, 2, 1] - m[s, 1, 2]
    q[s, 1] = m[s, 0, 2] - m[s, 2, 0]
    q[s, 2] = m[s, 1, 0] - m[s, 0, 1]
    q[s, 3] = 1 + tr[s]
    # Cases x, y, z largest: i is the pivot axis, j and k the cyclic others.
    for i in range(3):
        j, k = (i + 1) % 3, (i + 2) % 3
        s = choice == i
        q[s, i] = 1 - tr[s] + 2 * m[s, i, i]
        q[s, j] = m[s, j, i] + m[s, i, j]
        q[s, k] = m[s, k, i] + m[s, i, k]
        q[s, 3] = m[s, k, j] - m[s, j, k]
    q /= np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., 3:] < 0, -q, q)


def from_axis_angle(axis, angle) -> np.ndarray:
    """Quaternions for rotations by ``angle`` (radians) about ``axis`` (normalized here)."""
    axis = np.asarray(axis, dtype=np.float64)
    if axis.shape[-1] != 3:
        raise ValueError(f"Expected `axis` to have shape (..., 3), got {axis.shape}.")
    n = np.linalg.norm(axis, axis=-1, keepdims=True)
    if np.any(n < ZERO_NORM):
        raise ValueError("Expected `axis` to be non-zero.")
    half = 0.5 * np.asarray(angle, dtype=np.float64)[..., None]
    xyz = axis / n * np.sin(half)
    # Broadcast the leading axes only: w is one component, not three.
    w = np.broadcast_to(np.cos(half), xyz.shape[:-1] + (1,))
    return np.concatenate([xyz, w], axis=-1)


def to_axis_angle(q) -> tuple[np.ndarray, np.ndarray]:
    """Axis (unit, ``(..., 3)``) and angle (radians in ``[0, π]``) of unit quaternions.

    The identity has no axis; ``(1, 0, 0)`` is returned for it.
    """
    q = as_quat(q)
    q = np.where(q[..., 3:] < 0, -q, q)
    s = np.linalg.norm(q[..., :3], axis=-1)
    ang = 2.0 * np.arctan2(s, q[..., 3])
    safe = np.where(s > ZERO_NORM, s, 1.0)[..., None]
    axis = np.where((s > ZERO_NORM)[..., None], q[..., :3] / safe, np.array([1.0, 0.0, 0.0]))
    return axis, ang


def from_rotvec(v) -> np.ndarray:
    """Quaternions from rotation vectors (axis × angle in radians), stable at 0."""
    v = np.asarray(v, dtype=np.float64)
    if v.shape[-1] != 3:
        raise ValueError(f"Expected `rotvec` to have shape (..., 3), got {v.shape}.")
    ang = np.linalg.norm(v, axis=-1, keepdims=True)
    # sin(θ/2)/θ = sinc(θ/2π)/2 stays finite as θ -> 0.
    scale = 0.5 * np.sinc(ang / (2 * np.pi))
    return np.concatenate([v * scale, np.cos(ang / 2)], axis=-1)


def as_rotvec(q) -> np.ndarray:
    """Rotation vectors (angle ≤ π) of unit quaternions."""
    axis, ang = to_axis_angle(q)
    return axis * ang[..., None]


def angle(a, b=None) -> np.ndarray:
    """Rotation angle in radians, in ``[0, π]``, between unit quaternions.

    ``angle(a, b)`` is the angle of ``a⁻¹ b``, sign-blind (``q`` and ``-q``
    give 0). ``angle(a)`` is the rotation angle of ``a`` itself. Computed as
    ``2 atan2(|v|, |w|)``, which stays accurate for tiny angles where
    ``acos`` of a dot product loses half the digits.
    """
    a = as_quat(a, "a")
    if b is None:
        v = a[..., :3]
        return 2.0 * np.arctan2(np.sqrt(np.einsum("...i,...i->...", v, v)), np.abs(a[..., 3]))
    b = as_quat(b, "b")
    if a.ndim == 1 and b.ndim == 1:   # one pair: work on (1, 4) so the steps below stay arrays
        return angle(a[None], b[None])[0]
    if a.shape == b.shape and a.size > 4 * ANGLE_BLOCK:
        # A block at a time: the ~35 passes below then run on temporaries that stay in cache
        # (on whole stacks they are memory-bound).
        flat_a, flat_b = a.reshape(-1, 4), b.reshape(-1, 4)
        out = np.empty(len(flat_a))
        for lo in range(0, len(flat_a), ANGLE_BLOCK):
            out[lo:lo + ANGLE_BLOCK] = _angle_between(flat_a[lo:lo + ANGLE_BLOCK], flat_b[lo:lo + ANGLE_BLOCK])
        return out.reshape(a.shape[:-1])
    return _angle_between(a, b)


#: Pairs per block in :func:`angle`.
ANGLE_BLOCK = 8192


def _angle_between(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`angle` of ``a⁻¹ b`` for float64 arrays ``(..., 4)``."""
    # r = a* b without stacking it: w = a · b, v = a_w b_v - b_w a_v - a_v × b_v.
    a, b = np.moveaxis(a, -1, 0), np.moveaxis(b, -1, 0)
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    w = ax * bx
    w += ay * by
    w += az * bz
    w += aw * bw
    sq = relative_vector_norm(a, b)
    np.abs(w, out=w)
    return np.multiply(2.0, np.arctan2(sq, w, out=sq), out=sq)


def relative_vector_norm(a, b) -> np.ndarray:
    """``|v|`` of ``a* b = (v, w)`` from component planes ``a``, ``b`` (x, y, z, w first:
    four arrays each), in their dtype: the sine of half the angle between unit rotations.
    ``v = a_w b_v - b_w a_v - a_v × b_v``, one component at a time, without stacking."""
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    sq = None
    for p, q, r1, r2, s1, s2 in ((bx, ax, ay, bz, az, by), (by, ay, az, bx, ax, bz), (bz, az, ax, by, ay, bx)):
        c = aw * p
        c -= bw * q
        c -= r1 * r2
        c += s1 * s2
        c *= c
        sq = c if sq is None else np.add(sq, c, out=sq)
    return np.sqrt(sq, out=sq)


def unflip(q, axis: int = 0) -> np.ndarray:
    """Hemisphere continuity along ``axis``: flip signs so neighbours have ``dot >= 0``.

    ``q`` and ``-q`` are the same rotation, but an interpolator that blends
    components (nlerp, Hermite splines, GPU players) goes the long way round
    between keys in opposite hemispheres. This keeps the first entry and
    chooses each later sign relative to its already-chosen predecessor, i.e.
    ``s_k = Π_{i≤k} sign(q_{i-1} · q_i)``; the rotations are unchanged.
    """
    q = np.moveaxis(as_quat(q), axis, 0)
    if q.shape[0] < 2:
        return np.moveaxis(q.copy(), 0, axis)
    d = np.sum(q[1:] * q[:-1], axis=-1)
    step = np.where(d < 0, -1.0, 1.0)
    sign = np.concatenate([np.ones((1,) + step.shape[1:]), np.cumprod(step, axis=0)], axis=0)
    return np.moveaxis(q * sign[..., None], 0, axis)


def nlerp(a, b, t, *, shortest: bool = True) -> np.ndarray:
    """Normalized linear interpolation ``normalize((1-t) a + t b)``.

    With ``shortest`` (default) ``b`` is negated where ``a · b < 0`` so the
    blend takes the short arc. ``t`` broadcasts against the leading axes.
    Returns exactly ``a`` at ``t = 0`` and ``±b`` at ``t = 1`` for unit input.
    Antipodal inputs at ``t = 0.5`` have no midpoint; the identity is
    returned there (see :func:`normalize`).
    """
    a = as_quat(a, "a")
    b = as_quat(b, "b")
    t = np.asarray(t, dtype=np.float64)[..., None]
    if shortest:
        b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    out, _ = normalize((1.0 - t) * a + t * b, return_mask=True)
    return out


def slerp(a, b, t, *, shortest: bool = True) -> np.ndarray:
    """Spherical linear interpolation between unit quaternions.

    ``slerp(a, b, t) = sin((1-t)Ω)/sin Ω · a + sin(tΩ)/sin Ω · b`` where Ω is
    the 4D angle between ``a`` and ``b``. Ω is taken as
    ``2 atan2(|a - b|, |a + b|)`` and the ratios are written with ``sinc``,
    so the formula has no branch and no division by a small ``sin Ω``: as
    Ω → 0 it becomes the plain lerp. At ``t = 0`` it returns ``a`` exactly
    (coefficients 1 and 0), at ``t = 1`` it returns ``b`` (or ``-b`` on the
    short arc). With ``shortest`` (default, as glTF requires) ``b`` is
    negated where ``a · b < 0``.
    """
    a = as_quat(a, "a")
    b = as_quat(b, "b")
    t = np.asarray(t, dtype=np.float64)[..., None]
    if shortest:
        b = np.where(np.sum(a * b, axis=-1, keepdims=True) < 0, -b, b)
    omega = 2.0 * np.arctan2(np.linalg.norm(a - b, axis=-1, keepdims=True),
                             np.linalg.norm(a + b, axis=-1, keepdims=True))
    x = omega / np.pi
    s = np.sinc(x)
    ca = (1.0 - t) * np.sinc((1.0 - t) * x) / s
    cb = t * np.sinc(t * x) / s
    return ca * a + cb * b
