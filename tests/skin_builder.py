"""A skinned character for the budget and streaming tests: a chain of joints, each with its
own rotation accessor (the same key times stored again per channel, as exporters write
them), and a cylinder of skinned vertices, two influences each.

Built with :mod:`gltf_builder` (json + numpy, independent of tweenkit's writer)."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from gltf_builder import Builder


def skinned_character(path: Path, *, joints: int = 18, vertices: int = 30_000, times: int = 800,
                      duration: float = 30.0, seed: int = 0) -> Path:
    """Write a ``joints``-long chain skinning ``vertices`` vertices, animated by one rotation
    channel per joint with ``times`` distinct, non-uniform key times (shared values, separate
    accessors), over ``duration`` seconds."""
    rng = np.random.default_rng(seed)
    b = Builder()
    b.doc["scenes"] = [{"nodes": [0, joints]}]
    for j in range(joints):
        b.node(name=f"joint_{j}", translation=[0.0, 1.0 if j else 0.0, 0.0],
               **({"children": [j + 1]} if j + 1 < joints else {}))
    # Vertices along the chain: each between two joints, weighted between them.
    y = rng.uniform(0, joints - 1, vertices)
    angle = rng.uniform(0, 2 * np.pi, vertices)
    pos = np.stack([0.3 * np.cos(angle), y, 0.3 * np.sin(angle)], axis=1)
    lo = np.minimum(np.floor(y), joints - 2)
    w1 = y - lo
    jnt = np.stack([lo, lo + 1, np.zeros_like(lo), np.zeros_like(lo)], axis=1)
    wts = np.stack([1 - w1, w1, np.zeros_like(w1), np.zeros_like(w1)], axis=1)
    prim = {"attributes": {"POSITION": b.accessor(pos, minmax=True), "JOINTS_0": b.accessor(jnt, "u2"),
                           "WEIGHTS_0": b.accessor(wts)}}
    b.doc["meshes"] = [{"primitives": [prim]}]
    ibm = np.tile(np.eye(4), (joints, 1, 1))
    ibm[:, 1, 3] = -np.arange(joints)           # column-major MAT4: translation in the last column
    b.doc["skins"] = [{"joints": list(range(joints)),
                       "inverseBindMatrices": b.accessor(ibm.transpose(0, 2, 1).reshape(joints, 16))}]
    b.node(name="body", mesh=0, skin=0)
    steps = rng.uniform(0.5, 1.5, times - 1)
    t = np.concatenate([[0.0], np.cumsum(steps)])
    t = t / t[-1] * duration
    channels = []
    for j in range(joints):
        a = 0.4 * np.sin(t * rng.uniform(0.5, 2.0) + rng.uniform(0, 6))
        q = np.stack([np.zeros_like(a), np.zeros_like(a), np.sin(a / 2), np.cos(a / 2)], axis=1)
        channels.append((j, "rotation", b.accessor(t, minmax=True), b.accessor(q), "LINEAR"))
    b.animation(channels, name="take")
    return b.write(path)
