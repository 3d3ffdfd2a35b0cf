"""USD source curves: a prim's rotation exactly as USD itself evaluates it between samples.

USD interpolates every attribute on its own, before the op stack is composed:

* ``xformOp:rotateX/Y/Z`` and ``xformOp:rotateXYZ`` … ``rotateZYX`` hold
  degrees, and the values are interpolated **per component, as authored**:
  a ``rotateZ`` going 0 → 360° between two samples is a full spin, and a
  ``rotateXYZ`` going through 90° in its middle angle takes whatever path
  the three angles take. A quaternion slerp between the two end rotations
  cannot represent that (it would not move at all for the full spin).
* ``xformOp:orient`` (quatf/quatd/quath) is slerped along the short arc
  (``GfSlerp``), like a glTF LINEAR rotation sampler.
* ``xformOp:transform`` (matrix4d) is interpolated element-wise; the rotation
  of the in-between matrix is the orthonormal (polar) factor of its linear part.

Outside its samples an attribute holds its first / last value; a static op
(a default value, no samples) is constant. The rotation of an op stack is the
product of its ops' rotations in ``xformOpOrder`` order
(``R = R_op0 · R_op1 · …``: the last op applies first, as USD composes
``M = op0 · op1 · …`` for column vectors); an ``!invert!`` op contributes its
inverse.

:class:`OpStackTrack` is that composed rotation as a :class:`~tweenkit.model.curves.Track`:
its ``values`` are the quaternions (x, y, z, w) at the union of the ops'
sample times, so everything in tweenkit that reads keys keeps working, and
its :meth:`~OpStackTrack.evaluate` is USD's evaluation above.
:class:`EulerOpTrack` is the same for stacks with an animated Euler op; it
also exposes :attr:`~EulerOpTrack.authored_order` (for the gimbal analysis)
and :meth:`~EulerOpTrack.evaluate_authored_euler` (``--method euler``: the
authored angles, in the op's own order, interpolated as they are).

Units: seconds and radians here; degrees exist only in the file. Quaternions
are x, y, z, w (the USD reader converts from Gf's real-first layout).
Not checked here: that quaternion samples are unit (the reader normalizes
them) and that values are finite (the reader refuses NaN).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tweenkit.maths import euler as E
from tweenkit.maths import quat as Q
from tweenkit.model.curves import Track, bracket

#: Three-axis Euler op types and their order (first-applied axis first).
EULER3_OPS = {f"rotate{o}": o for o in E.ORDERS}
#: Single-axis rotate op types and their axis index.
AXIS_OPS = {"rotateX": 0, "rotateY": 1, "rotateZ": 2}
#: Every op type that carries rotation.
ROTATION_OPS = set(EULER3_OPS) | set(AXIS_OPS) | {"orient", "transform"}
#: The Euler order whose first axis is a single-axis op's axis (no lock possible
#: for a one-axis rotation: its middle angle stays 0).
AXIS_FIRST_ORDER = {0: "XYZ", 1: "YZX", 2: "ZXY"}


def lerp_samples(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Per-element linear interpolation of samples ``values (K, ...)`` at ``t``, clamped
    outside (USD's held ends); a key time returns its sample exactly."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if len(times) == 1:
        return np.repeat(values[:1], len(t), axis=0)
    k, s = bracket(times, t)
    s = s.reshape((-1,) + (1,) * (values.ndim - 1))
    a, b = values[k], values[k + 1]
    out = a + s * (b - a)
    # Exact key values at and beyond the ends (a + 1 * (b - a) may differ from b by rounding).
    out[t >= times[-1]] = values[-1]
    out[t <= times[0]] = values[0]
    return out


def slerp_samples(times: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Short-arc slerp of unit quaternion samples ``(K, 4)`` at ``t`` (GfSlerp), clamped outside."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    if len(times) == 1:
        return np.repeat(values[:1], len(t), axis=0)
    k, s = bracket(times, t)
    out = Q.slerp(values[k], values[k + 1], s)
    out[t >= times[-1]] = values[-1]
    out[t <= times[0]] = values[0]
    return out


def matrix_trs(m: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Translation ``(N, 3)``, rotation ``(N, 4)`` and scale ``(N, 3)`` of column-vector
    matrices ``(N, 4, 4)`` with ``M ≈ T · R · S``.

    Scale is the length of each column of the linear part; a negative
    determinant (a mirror) puts the sign on the x scale. The rotation is the
    orthonormal polar factor of the scale-free linear part, so shear is dropped
    rather than leaking into the rotation.
    """
    m = np.asarray(m, dtype=np.float64).reshape(-1, 4, 4)
    lin = m[:, :3, :3]
    t = m[:, :3, 3].copy()
    s = np.linalg.norm(lin, axis=1)
    s = np.where(s > 1e-300, s, 1.0)
    det = np.linalg.det(lin)
    s[:, 0] = np.where(det < 0, -s[:, 0], s[:, 0])
    r0 = lin / s[:, None, :]
    u, _, vt = np.linalg.svd(r0)
    r = u @ vt
    bad = np.linalg.det(r) < 0  # only for degenerate (zero-scale) input
    if np.any(bad):
        u[bad, :, -1] *= -1
        r[bad] = u[bad] @ vt[bad]
    return t, Q.normalize(Q.from_matrix(r), return_mask=True)[0], s


def trs_matrix(t: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """``T · R · S`` column-vector matrices ``(N, 4, 4)``."""
    n = len(q)
    m = np.zeros((n, 4, 4))
    m[:, :3, :3] = Q.to_matrix(q) * np.asarray(s, dtype=np.float64).reshape(n, 1, 3)
    m[:, :3, 3] = t
    m[:, 3, 3] = 1.0
    return m


@dataclass
class RotationOp:
    """One rotation-carrying xformOp of a prim's stack, with its samples.

    ``name`` is the attribute name (``xformOp:rotateY:zoomedIn``); ``op_type``
    the op type token (``rotateY``, ``rotateXYZ``, ``orient``, ``transform``);
    ``precision`` ``"half" | "float" | "double"``; ``type_name`` the Sdf value
    type name (``float``, ``float3``, ``quatf``, ``matrix4d``). ``times`` are
    seconds ``(K,)``; ``values`` are, per op type: single-axis ``(K, 1)``
    radians; three-axis ``(K, 3)`` radians **in the order's sequence** (first
    applied axis first, not USD's X, Y, Z packing); orient ``(K, 4)`` unit
    x, y, z, w; transform ``(K, 4, 4)`` column-vector matrices. A static op
    has one value and ``animated = False``.
    """

    name: str
    op_type: str
    inverted: bool
    precision: str
    type_name: str
    times: np.ndarray
    values: np.ndarray
    animated: bool

    @property
    def order(self) -> str | None:
        """The Euler order of a three-axis op, else None."""
        return EULER3_OPS.get(self.op_type)

    @property
    def is_euler(self) -> bool:
        return self.op_type in EULER3_OPS or self.op_type in AXIS_OPS

    def raw_at(self, t) -> np.ndarray:
        """The op's own value at ``t`` as USD interpolates it (units as :attr:`values`)."""
        if self.op_type == "orient":
            return slerp_samples(self.times, self.values, t)
        return lerp_samples(self.times, self.values, t)

    def quat_at(self, t) -> np.ndarray:
        """The op's rotation ``(T, 4)`` at ``t`` (its inverse for an ``!invert!`` op)."""
        return self.quat_of(self.raw_at(t))

    def quat_of(self, raw: np.ndarray) -> np.ndarray:
        """Rotation of raw op values (units as :attr:`values`), inversion applied."""
        if self.op_type in AXIS_OPS:
            axis = np.zeros(3)
            axis[AXIS_OPS[self.op_type]] = 1.0
            q = Q.from_axis_angle(axis, raw[:, 0])
        elif self.op_type in EULER3_OPS:
            q = E.to_quat(raw, self.order)
        elif self.op_type == "orient":
            q = raw
        else:
            q = matrix_trs(raw)[1]
        return Q.conj(q) if self.inverted else q


def compose(ops: list[RotationOp], t) -> np.ndarray:
    """Rotation ``(T, 4)`` of an op list at ``t``: ``q_op0 · q_op1 · …`` (stack order)."""
    t = np.atleast_1d(np.asarray(t, dtype=np.float64))
    q = Q.identity((len(t),))
    for op in ops:
        q = Q.mul(q, op.quat_at(t))
    return q


def key_times(ops: list[RotationOp]) -> np.ndarray:
    """Union of the animated ops' sample times (seconds), or the first op's if none is animated."""
    animated = [op.times for op in ops if op.animated]
    if not animated:
        return np.asarray(ops[0].times[:1], dtype=np.float64)
    return np.unique(np.concatenate(animated))


def stack_authored_order(ops: list[RotationOp]) -> str | None:
    """The Euler order an op stack's animated Euler ops are authored in, or None.

    One animated three-axis op: its order. Animated single-axis ops about
    distinct axes (and no animated three-axis op): the axes in the order they
    apply (last op in the stack first), completed with the missing axes (a
    lone ``rotateY`` is ``YZX``: its middle angle is always 0, so no lock).
    Anything else (two three-axis ops, one axis twice): None.
    """
    animated = [op for op in ops if op.animated and op.is_euler]
    three = [op for op in animated if op.op_type in EULER3_OPS]
    if three:
        return three[0].order if len(three) == 1 and len(animated) == 1 else None
    axes = [AXIS_OPS[op.op_type] for op in reversed(animated)]
    if not axes or len(set(axes)) != len(axes):
        return None
    if len(axes) == 1:
        return AXIS_FIRST_ORDER[axes[0]]
    rest = [a for a in (0, 1, 2) if a not in axes]
    return "".join("XYZ"[a] for a in axes + rest)


@dataclass
class OpStackTrack(Track):
    """The rotation of a prim's op stack, evaluated as USD does (see the module docstring).

    ``values`` are the composed quaternions at :func:`key_times` (neighbours
    unflipped: the sign of a composed Euler rotation means nothing), and
    ``interpolation`` is ``"LINEAR"``. :meth:`evaluate` does *not* slerp those
    keys: it evaluates every op and composes.
    """

    ops: list = field(default_factory=list)

    @classmethod
    def from_ops(cls, ops: list[RotationOp], meta: dict | None = None, **kw) -> "OpStackTrack":
        times = key_times(ops)
        values = compose(ops, times)
        if any(op.is_euler and op.animated for op in ops):
            values = Q.unflip(values)
        return cls(times, values, "LINEAR", True, meta=dict(meta or {}), ops=list(ops), **kw)

    def evaluate(self, t) -> np.ndarray:
        """Rotations ``(T, 4)`` at ``t`` (seconds): every op as USD interpolates it, composed."""
        return compose(self.ops, t)

    def op_values(self, index: int, t) -> np.ndarray:
        """Op ``index``'s own values at ``t`` (units as :attr:`RotationOp.values`)."""
        return self.ops[index].raw_at(t)


@dataclass
class EulerOpTrack(OpStackTrack):
    """An op stack with an animated Euler op (``rotateX`` … ``rotateZYX``).

    ``authored_order`` (also in ``meta["authored_order"]``) is the order of
    the animated Euler op(s), see :func:`stack_authored_order`.
    :meth:`evaluate_authored_euler` is what ``--method euler`` means on USD:
    the authored angles interpolated per component in their own order,
    without re-unwrapping; it is the same curve as :meth:`evaluate`.
    """

    authored_order: str | None = None

    def __post_init__(self):
        super().__post_init__()
        if self.authored_order is None:
            self.authored_order = stack_authored_order(self.ops)
        self.meta.setdefault("authored_order", self.authored_order)

    def evaluate_authored_euler(self, t) -> np.ndarray:
        """Rotations at ``t`` from the authored angles interpolated per component."""
        return self.evaluate(t)

    def authored_angles(self, t) -> list[np.ndarray]:
        """Each animated Euler op's angles (radians, the op's own sequence) at ``t``."""
        return [op.raw_at(t) for op in self.ops if op.animated and op.is_euler]


@dataclass
class MatrixScaleTrack(Track):
    """Scale of an animated ``xformOp:transform``: column lengths of the element-wise
    interpolated matrix (what USD evaluates), with the sign of a mirror on x."""

    matrices: np.ndarray = None

    def evaluate(self, t) -> np.ndarray:
        return matrix_trs(lerp_samples(self.times, self.matrices, t))[2]
