"""Euler angles for the six Tait–Bryan orders, both ways, with unwrapping.

Conventions (see CONTRIBUTING.md):

* Orders are named as in USD, Blender and Maya. ``"XYZ"`` rotates about X
  first, then Y, then Z, each about the *parent's fixed* axes, so its matrix
  is ``Rz(c) · Ry(b) · Rx(a)``: scipy's lowercase (extrinsic) ``"xyz"``.
* Angles are radians, shape ``(..., 3)``, packed **in the order's sequence**:
  ``angles[..., 0]`` is about the first axis of the order, ``[..., 2]`` about
  the last. (USD packs ``rotateZXY`` values as X, Y, Z; convert at the USD
  boundary with :func:`pack_xyz` / :func:`unpack_xyz`.)
* For order ``ABC`` the middle angle ``b`` lies in ``[-π/2, π/2]`` and the
  decomposition is singular (gimbal lock) at ``b = ±π/2``: only ``a ± c``
  is determined there. The *margin* ``π/2 - |b|`` measures the distance
  from lock and is returned as data, never as a warning.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tweenkit.maths import quat as Q

#: The six Tait–Bryan orders, first-applied axis first.
ORDERS = ("XYZ", "XZY", "YXZ", "YZX", "ZXY", "ZYX")

#: Below this margin (radians) the first/last split is arbitrary; the last
#: angle is then taken from the previous frame (or 0) and the first absorbs
#: the rest.
SINGULAR_MARGIN = 1e-7

#: Axis name to its index in a vector (and in a quaternion's x, y, z).
AXIS_INDEX = {"X": 0, "Y": 1, "Z": 2}


def check_order(order: str) -> str:
    """Return ``order`` upper-cased, or raise ValueError naming the six valid ones."""
    o = str(order).upper()
    if o not in ORDERS:
        raise ValueError(f"Expected an Euler order among {', '.join(ORDERS)}, got {order!r}.")
    return o


def order_axes(order: str) -> tuple[int, int, int, float]:
    """``(i, j, k, parity)`` of ``order``: the indices of its first, middle and last axis, and
    +1.0 for the cyclic orders (XYZ, YZX, ZXY), −1.0 for the others (the sign in the matrix terms)."""
    i, j, k = (AXIS_INDEX[c] for c in check_order(order))
    parity = 1.0 if (j - i) % 3 == 1 else -1.0  # +1 for the cyclic orders XYZ, YZX, ZXY
    return i, j, k, parity


def _axis_quat(axis: int, ang: np.ndarray) -> np.ndarray:
    out = np.zeros(ang.shape + (4,))
    out[..., axis] = np.sin(ang / 2)
    out[..., 3] = np.cos(ang / 2)
    return out


def to_quat(angles, order: str = "XYZ") -> np.ndarray:
    """Quaternions ``q_C(c) · q_B(b) · q_A(a)`` for angles packed in ``order``'s sequence."""
    ang = np.asarray(angles, dtype=np.float64)
    if ang.ndim == 0 or ang.shape[-1] != 3:
        raise ValueError(f"Expected `angles` to have shape (..., 3), got {ang.shape}.")
    o = check_order(order)
    qa, qb, qc = (_axis_quat(AXIS_INDEX[ax], ang[..., n]) for n, ax in enumerate(o))
    return Q.mul(qc, Q.mul(qb, qa))


def middle_angle(m: np.ndarray, order: str = "XYZ") -> np.ndarray:
    """The middle angle ``b`` (radians, in ``[-π/2, π/2]``) of the principal solution of rotation
    matrices ``(..., 3, 3)`` in ``order``: ``from_matrix(m, order)[..., 1]``, the same bits, for
    a fraction of the work (the margin to lock needs nothing else)."""
    i, j, k, e = order_axes(order)
    return np.arctan2(-e * m[..., k, i], np.hypot(m[..., i, i], m[..., j, i]))


def _from_matrix(m: np.ndarray, order: str, last_hint: np.ndarray | None = None):
    i, j, k, e = order_axes(order)
    # The same expressions as middle_angle, so both give the same bits.
    cos_b = np.hypot(m[..., i, i], m[..., j, i])
    b = np.arctan2(-e * m[..., k, i], cos_b)
    a = np.arctan2(e * m[..., k, j], m[..., k, k])
    c = np.arctan2(e * m[..., j, i], m[..., i, i])
    singular = cos_b < SINGULAR_MARGIN
    if np.any(singular):
        c_s = np.zeros(np.count_nonzero(singular)) if last_hint is None else last_hint[singular]
        # Undo the chosen last rotation, R' = R_C(-c) R = R_B(b) R_A(a), and read a from R'.
        undo = Q.to_matrix(_axis_quat(k, -c_s))
        ms = undo @ m[singular]
        a[singular] = np.arctan2(-e * ms[..., j, k], ms[..., j, j])
        c[singular] = c_s
    return np.stack([a, b, c], axis=-1), singular


@dataclass(frozen=True)
class Decomposition:
    """Euler angles of a rotation sequence and how close each frame is to lock.

    ``angles``: radians ``(N, 3)`` in the order's sequence; ``margin``: radians
    ``(N,)``, ``π/2 - |b|`` of the principal solution; ``singular``: frames
    within :data:`SINGULAR_MARGIN` of lock, where the split between the first
    and last angle was chosen, not measured.
    """

    order: str
    angles: np.ndarray
    margin: np.ndarray
    singular: np.ndarray


def from_quat(q, order: str = "XYZ") -> np.ndarray:
    """Principal Euler angles (``b`` in ``[-π/2, π/2]``) of unit quaternions.

    Sign-blind (``q`` and ``-q`` agree). At lock the last angle is 0.
    """
    q = Q.as_quat(q)
    # Flatten to (N, 3, 3): the locked-frame fix-up assigns through a boolean mask,
    # which a 0-d result (a single quaternion) does not support.
    angles, _ = _from_matrix(Q.to_matrix(q).reshape(-1, 3, 3), order)
    return angles.reshape(q.shape[:-1] + (3,))


def from_matrix(m, order: str = "XYZ") -> np.ndarray:
    """Principal Euler angles ``(N, 3)`` of rotation matrices ``(N, 3, 3)`` (see :func:`from_quat`):
    for callers that decompose one matrix stack in several orders."""
    return _from_matrix(np.asarray(m, dtype=np.float64), check_order(order))[0]


def margin(angles) -> np.ndarray:
    """Distance of the middle angle from ±π/2, radians, for any (unwrapped) angles.

    Works on unwrapped sequences too: ``b`` is folded back into ``[-π/2, π/2]``
    first, since ``π - b`` with ``a + π, c + π`` is the same rotation.
    """
    return lock_distance(np.asarray(angles, dtype=np.float64)[..., 1])


def lock_distance(b) -> np.ndarray:
    """Distance of middle angles ``b`` (radians, any branch) from the nearest lock ``π/2 + kπ``."""
    b = np.asarray(b, dtype=np.float64)
    # Distance to the nearest lock π/2 + kπ, by remainder: folding through
    # arcsin(sin b) is flat at lock and returned 0 for margins below ~1.5e-8.
    r = np.mod(b - np.pi / 2, np.pi)
    return np.minimum(r, np.pi - r)


def _wrap(x: np.ndarray) -> np.ndarray:
    return (x + np.pi) % (2 * np.pi) - np.pi


def decompose(q, order: str = "XYZ") -> Decomposition:
    """Continuous Euler angles of a *sequence* of rotations (axis 0 is time).

    Each frame has two solutions, ``(a, b, c)`` and ``(a + π, π - b, c + π)``.
    Between neighbours the one closer to the previous frame is kept (a switch
    happens when the path crosses lock, and the middle angle then continues
    past ±90° instead of bouncing back while the others jump by 180°). Then
    every angle is unwrapped by multiples of 2π. Near-lock frames take their
    last angle from the previous regular frame, so the split stays smooth.
    """
    o = check_order(order)
    q = Q.as_quat(q)
    if q.ndim != 2:
        raise ValueError(f"Expected `quat` to have shape (N, 4), got {q.shape}.")
    m = Q.to_matrix(q)
    angles, singular = _from_matrix(m, o)
    if np.any(singular) and not np.all(singular):
        # Forward-fill the last angle of the latest regular frame into locked frames.
        idx = np.where(~singular, np.arange(len(q)), 0)
        np.maximum.accumulate(idx, out=idx)
        hint = angles[idx, 2]
        hint[:np.argmax(~singular)] = angles[np.argmax(~singular), 2]
        angles, singular = _from_matrix(m, o, hint)
    marg = np.pi / 2 - np.abs(angles[:, 1])
    if len(q) > 1:
        alt = angles + np.array([np.pi, 0.0, np.pi])
        alt[:, 1] = np.pi - angles[:, 1]
        d_same = np.abs(_wrap(np.diff(angles, axis=0))).sum(axis=1)
        d_cross = np.abs(_wrap(alt[1:] - angles[:-1])).sum(axis=1)
        # dist(alt_k, alt_{k-1}) equals dist(p_k, p_{k-1}), so each step's switch
        # is independent and the branch is the running parity of the switches.
        branch = np.concatenate([[0], np.cumsum(d_cross < d_same - 1e-12) % 2]).astype(bool)
        angles = np.where(branch[:, None], alt, angles)
        angles = np.unwrap(angles, axis=0)
        # The whole sequence has a twin on the other branch. Keep the one whose
        # middle angle stays nearer 0 (what an animator would have keyed), with
        # every angle's first frame in (-π, π].
        twin = angles + np.array([np.pi, 0.0, np.pi])
        twin[:, 1] = np.pi - angles[:, 1]
        seqs = []
        for seq in (angles, twin):
            seq = seq - 2 * np.pi * np.round(seq[:1] / (2 * np.pi))
            seqs.append(seq)
        angles = min(seqs, key=lambda s: float(np.mean(np.abs(s[:, 1]))))
    return Decomposition(o, angles, marg, singular)


def unwrap(angles) -> np.ndarray:
    """Unwrap each angle of an ``(N, 3)`` sequence by multiples of 2π (no branch switch)."""
    return np.unwrap(np.asarray(angles, dtype=np.float64), axis=0)


def pack_xyz(angles, order: str) -> np.ndarray:
    """Reorder angles from ``order``'s sequence to X, Y, Z components (USD's packing)."""
    ang = np.asarray(angles, dtype=np.float64)
    out = np.empty_like(ang)
    for n, ax in enumerate(check_order(order)):
        out[..., AXIS_INDEX[ax]] = ang[..., n]
    return out


def unpack_xyz(xyz, order: str) -> np.ndarray:
    """Reorder X, Y, Z components into ``order``'s sequence (inverse of :func:`pack_xyz`)."""
    v = np.asarray(xyz, dtype=np.float64)
    return np.stack([v[..., AXIS_INDEX[ax]] for ax in check_order(order)], axis=-1)
